"""An independent linear yaw-roll model of the tractor-semitrailer from a numeric Lagrangian, with the
liquid as a rigid part plus a pendulum (test and doc reference only; written apart from tankmj's vehicle
code: no kernel, no MuJoCo at run time).

**Coordinates** q: tractor lateral position y1 (of its cg) and yaw psi1, its roll phi1; the fifth wheel's
yaw gam and roll rho (the trailer's attitude R2 = R1 Rz(gam) Rx(rho), MuJoCo's joint chain); each axle's
roll u_k relative to its unit (R_axle = R_unit Rx(u_k)); the liquid's pendulum x (the displacement of its
bob relative to the tank, along the tank's y: x = l1 beta, beta its angle from the tank's vertical).
Bounce, pitch and the longitudinal motion do not enter: by the vehicle's mirror symmetry they decouple
from these at first order.

**Lagrangian.** Every body is a point mass with an inertia tensor, its position a function of q through
exact rotations: M = sum m J_p^T J_p + J_w^T I J_w (J_p, J_w: the Jacobians of its cg and of its angular
velocity at q = 0, central differences); V = gravity + springs + tyres, exact, its Hessian K at q = 0
(the static equilibrium: the gradient vanishes there). Springs: per axle 2 x K1 (s/2 sin u)^2 / 2 plus the
auxiliary roll stiffness (the deflection of tankmj's eq. 4.21 reading, linear in sin u); the fifth wheel
K5 rho^2 / 2; each tyre kz delta^2 / 2 with delta the deflection along the rolled wheel plane from the
wheel centre to the road (duals at +-d/2 on the spin axis), delta at rest the static load over kz (the
lever rule on the vehicle file's numbers). Dampers (Rayleigh): suspension D per spring, the fifth wheel's
roll damping, the tyres' vertical damping, the pendulum's 2 zeta omega m1.

**Liquid variants** (``liquid``):

- ``lagrange``: rigid part m0 at h0 with its own roll inertia I0 (potential flow,
  tankmj.liquid.slosh_equivalent) and yaw inertia Izz; the pendulum hinged at h1 + l1 on the tank. Its
  mass matrix is symmetric: the pendulum is driven by its hinge's acceleration.
- ``kernel``: tankmj's dynamic liquid as its kernel has it (docs/slosh.md "In the vehicle"): the rigid part
  with the roll inertia the table gives the liquid body (``I0``), and the mode's equation driven by the
  body force at the tank origin instead of at the bob: its row gets m1 (J_y(0) - J_y(h1)) q''.
- ``ks``: the kineto-static liquid: one rigid body (mass M at its static cg, roll inertia ``I_liquid``)
  whose cg moves along the tank's y by d = J s, s = f_y / f_z the body force's slope; ``drive`` says
  which acceleration: ``accelerometer`` (the tank origin's: the thesis and tankmj today) or ``rigid``
  (the trailer's planar (yaw-plane) motion at the tank, and the tank's tilt: no roll vibration). The
  offset's weight acts on the roll (d'Alembert terms of the offset are second order).
- ``solid``: M rigid at its static cg with ``I_liquid``.

**Tyres at speed** U > 0: lateral force -C alpha and aligning moment N alpha, alpha = v_lat / U - psi_w
- delta (v_lat the contact point's lateral velocity, psi_w the wheel's heading, delta the steer of a
steered axle), C, N at the static load (the reference Magic Formula, tests/reference_tire.py), no
relaxation. Parked (U = 0), two models: each axle group's mean contact point pinned (``parked``; the tyres'
standstill lateral damping is far stiffer than the inertia forces at these frequencies), which fixes y1, psi1
and gam; or nothing pinned and each tyre's standstill slip a damper (``parked_damped``): a wheel that does
not roll has no heading term in its slip, alpha = v_lat / v_min (v_min the slip's speed floor), so Fy = -C
v_lat / v_min and Mz = N v_lat / v_min, with no lateral spring; its modes are the damped ones of (M, C, K).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from scipy.linalg import eig, null_space
from scipy.signal import cont2discrete

G = 9.80665
EPS = 1e-6


def Rx(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def Rz(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def vee(W):
    return np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2


@dataclass
class Body:
    """A rigid body at rest: its frame (``tractor``, ``trailer``, ``axle<k>`` (1-based) or ``tank``), mass
    (kg), cg (world, m, tractor cg at (0, 0, h1)) and inertia about the cg (world axes, kg m^2)."""

    frame: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass
class Liquid:
    """The liquid's data (tank frame heights): mass M, static cg height zc, the table's dcg_y/dslope J
    (m per unit f_y / f_z; negative: the liquid moves against the body force's slope), the table's roll
    and yaw inertias about the cg (frozen liquid), the pendulum (m1, omega1, h1 its bob's height at rest)
    and the rigid part's own roll inertia I0 (``lagrange``: potential flow; ``kernel``: the table's less
    the two masses' parallel-axis terms), the slosh damping ratio."""

    M: float
    zc: float
    J: float
    Ixx: float
    Izz: float
    m1: float = 0.0
    omega1: float = 1.0
    h1: float = 0.0
    I0: float = 0.0
    zeta: float = 0.0

    @property
    def l1(self):
        return G / self.omega1**2

    @property
    def m0(self):
        return self.M - self.m1

    @property
    def h0(self):
        return (self.M * self.zc - self.m1 * self.h1) / self.m0


class ParkedMode(NamedTuple):
    """A damped mode of the parked vehicle: its damped frequency (Hz; the ringing's), undamped natural
    frequency (Hz) and damping ratio."""

    frequency_hz: float
    natural_hz: float
    zeta: float


@dataclass
class Tyre:
    """Per axle: kz, cz (vertical, per tyre), C, N (cornering and aligning stiffness per tyre at its static
    load)."""

    kz: float
    cz: float = 0.0
    C: float = 0.0
    N: float = 0.0


@dataclass
class RollYaw:
    """The model of vehicle file ``p`` (its numbers only), bodies as built (``Body`` list, without the
    liquid), tyres per axle, the liquid and its variant (module docstring)."""

    p: object
    bodies: list
    tyres: list
    liquid: Liquid
    variant: str = "lagrange"
    drive: str = "accelerometer"
    I_liquid: float | None = None  # ks / solid: the liquid body's roll inertia (None: the table's Ixx)
    names: list = field(default_factory=list)

    def __post_init__(self):
        p = self.p
        t, s, fw = p["tractor"], p["semitrailer"], p["fifth_wheel"]
        self.h1 = t["cg_height_m"]
        self.K0 = np.array([-fw["tractor_cg_to_fifth_wheel_m"], 0.0, fw["height_m"]])
        self.T0 = self.K0 + np.array([s["tank_x_from_kingpin_m"], 0.0, s["tank_bottom_height_m"] - fw["height_m"]])
        self.ax = p.axles
        self.n_ax = len(self.ax)
        self.names = ["y1", "psi1", "phi1", "gam", "rho"] + [f"u{k + 1}" for k in range(self.n_ax)]
        if self.variant in ("lagrange", "kernel"):
            self.names.append("x")
        self.n = len(self.names)
        self.i = {nm: j for j, nm in enumerate(self.names)}
        self.F0 = self._static_tyre_loads()

    # --- kinematics ------------------------------------------------------------------------------------
    def _frames(self, q):
        """Frame poses (R, origin, rest origin) at q."""
        i = self.i
        R1 = Rz(q[i["psi1"]]) @ Rx(q[i["phi1"]])
        o1 = np.array([0.0, q[i["y1"]], self.h1])
        O1 = np.array([0.0, 0.0, self.h1])
        R2 = R1 @ Rz(q[i["gam"]]) @ Rx(q[i["rho"]])
        K = o1 + R1 @ (self.K0 - O1)
        fr = {"tractor": (R1, o1, O1), "trailer": (R2, K, self.K0)}
        fr["tank"] = fr["trailer"]
        for k, a in enumerate(self.ax):
            R, o, O = fr[a.unit]
            C0 = np.array([a.x_m + (self.K0[0] if a.unit == "trailer" else 0.0), 0.0, a.roll_center_height_m])
            fr[f"axle{k + 1}"] = (R @ Rx(q[i[f"u{k + 1}"]]), o + R @ (C0 - O), C0)
        return fr

    def point(self, q, frame, P):
        R, o, O = self._frames(q)[frame]
        return o + R @ (np.asarray(P, float) - O)

    def rot(self, q, frame):
        return self._frames(q)[frame][0]

    def _jac(self, f):
        """d f(q) / dq at q = 0 (central differences), f -> array."""
        cols = []
        for j in range(self.n):
            e = np.zeros(self.n)
            e[j] = EPS
            cols.append((np.asarray(f(e)) - np.asarray(f(-e))) / (2 * EPS))
        return np.stack(cols, -1)

    def _hess(self, f):
        n = self.n
        H = np.zeros((n, n))
        h = 1e-4
        for a in range(n):
            for b in range(a, n):
                ea, eb = np.zeros(n), np.zeros(n)
                ea[a], eb[b] = h, h
                H[a, b] = H[b, a] = (f(ea + eb) - f(ea - eb) - f(eb - ea) + f(-ea - eb)) / (4 * h * h)
        return H

    def _wjac(self, frame):
        return self._jac(lambda q: vee(self.rot(q, frame)))

    # --- the tyres -------------------------------------------------------------------------------------
    def _tyre_points(self):
        """Per tyre: (axle index, lateral offset y, wheel centre at rest)."""
        out = []
        for k, a in enumerate(self.ax):
            ys = [a.tire_track_m / 2, -a.tire_track_m / 2]
            if a.tires_per_side == 2:
                ys = [y + o for y in ys for o in (a.dual_spacing_m / 2, -a.dual_spacing_m / 2)]
            xw = a.x_m + (self.K0[0] if a.unit == "trailer" else 0.0)
            for y in ys:
                out.append((k, y, np.array([xw, y, a.loaded_tire_radius_m])))
        return out

    def _static_tyre_loads(self):
        """Static load per axle (N) by the lever rule on the bodies' masses (trailer on the kingpin and its
        group, tractor on its two groups, a group's axles alike), each axle's own weight added."""
        ax = self.ax
        L = self.liquid
        tr = [k for k, a in enumerate(ax) if a.unit == "trailer"]
        tc = [k for k, a in enumerate(ax) if a.unit == "tractor"]
        sprung = {"tractor": [0.0, 0.0], "trailer": [0.0, 0.0]}  # mass, mass * x
        for b in self.bodies:
            if b.frame in sprung:
                sprung[b.frame][0] += b.mass
                sprung[b.frame][1] += b.mass * b.com[0]
        sprung["trailer"][0] += L.M
        sprung["trailer"][1] += L.M * self.T0[0]
        m2, x2 = sprung["trailer"][0], sprung["trailer"][1] / sprung["trailer"][0]
        xg = np.mean([ax[k].x_m for k in tr]) + self.K0[0]
        w_grp = m2 * G * (x2 - self.K0[0]) / (xg - self.K0[0])
        W5 = m2 * G - w_grp
        W = np.zeros(len(ax))
        W[tr] = w_grp / len(tr)
        groups = list(dict.fromkeys(ax[k].group for k in tc))
        mem = [[k for k in tc if ax[k].group == g] for g in groups]
        xf, xr = (np.mean([ax[k].x_m for k in m]) for m in mem)
        m1, x1 = sprung["tractor"][0], sprung["tractor"][1] / sprung["tractor"][0]
        rear = (m1 * G * (x1 - xf) + W5 * (self.K0[0] - xf)) / (xr - xf)
        W[mem[0]] = (m1 * G + W5 - rear) / len(mem[0])
        W[mem[1]] = rear / len(mem[1])
        for b in self.bodies:
            if b.frame.startswith("axle"):
                W[int(b.frame[4:]) - 1] += b.mass * G
        return W

    def _deflections(self, q):
        """Each tyre's deflection change from rest along its rolled wheel plane (m)."""
        out = []
        for k, y, W0 in self._tyre_points():
            fr = f"axle{k + 1}"
            Wc = self.point(q, fr, W0)
            dz = self.rot(q, fr)[2, 2]  # cos of the wheel plane's tilt: its in-plane down direction's z
            out.append(W0[2] - Wc[2] / dz)
        return np.array(out)

    def _contacts(self, q):
        """World positions of the material points of each wheel at its contact point (the rolled plane
        meets the road; duals at their own y)."""
        out = []
        for k, y, W0 in self._tyre_points():
            fr = f"axle{k + 1}"
            # the material point a loaded radius below the centre along the wheel plane (at rest: on the road)
            out.append(self.point(q, fr, W0 - np.array([0.0, 0.0, W0[2]])))
        return np.array(out)

    # --- matrices ---------------------------------------------------------------------------------------
    def _liquid_bodies(self):
        """The liquid's rigid bodies (tank frame): what carries its mass besides the pendulum."""
        L, T0 = self.liquid, self.T0
        if self.variant in ("lagrange", "kernel"):
            I = np.diag([L.I0, 0.0, L.Izz])
            return [Body("tank", L.m0, T0 + np.array([0.0, 0.0, L.h0]), I)]
        Ixx = L.Ixx if self.I_liquid is None else self.I_liquid
        return [Body("tank", L.M, T0 + np.array([0.0, 0.0, L.zc]), np.diag([Ixx, 0.0, L.Izz]))]

    def _bob(self, q):
        L = self.liquid
        beta = q[self.i["x"]] / L.l1
        H = L.h1 + L.l1
        return self.point(q, "tank", self.T0 + np.array([0.0, L.l1 * math.sin(beta), H - L.l1 * math.cos(beta)]))

    def matrices(self):
        """(M, C, K) of the free vehicle (C, K without the tyres' lateral forces: see :meth:`lateral`)."""
        n = self.n
        Mm, K, Cm = np.zeros((n, n)), np.zeros((n, n)), np.zeros((n, n))
        bodies = self.bodies + self._liquid_bodies()
        for b in bodies:
            Jp = self._jac(lambda q, b=b: self.point(q, b.frame, b.com))
            Jw = self._wjac(b.frame)
            Mm += b.mass * Jp.T @ Jp + Jw.T @ b.inertia @ Jw
        L = self.liquid
        dyn = self.variant in ("lagrange", "kernel")
        if dyn:
            Jb = self._jac(self._bob)
            Mm += L.m1 * Jb.T @ Jb
            ix = self.i["x"]
            Cm[ix, ix] += 2 * L.zeta * L.omega1 * L.m1
            if self.variant == "kernel":
                y_t = self.rot(np.zeros(n), "tank")[:, 1]
                J0 = self._jac(lambda q: self.point(q, "tank", self.T0))
                Jh = self._jac(lambda q: self.point(q, "tank", self.T0 + np.array([0, 0, L.h1])))
                Mm[ix] += L.m1 * y_t @ (J0 - Jh)

        def V(q):
            v = sum(b.mass * G * self.point(q, b.frame, b.com)[2] for b in bodies)
            if dyn:
                v += L.m1 * G * self._bob(q)[2]
            for k, a in enumerate(self.ax):
                u = q[self.i[f"u{k + 1}"]]
                v += a.K1_N_per_m * (a.spring_spacing_m / 2 * math.sin(u)) ** 2 + 0.5 * a.auxiliary_roll_stiffness_Nm_per_rad * u * u
            v += 0.5 * self.p["fifth_wheel"]["roll_stiffness_Nm_per_rad"] * q[self.i["rho"]] ** 2
            d = self._deflections(q)
            for t, (k, _, _) in enumerate(self._tyre_points()):
                d0 = self.F0[k] / len([1 for kk, _, _ in self._tyre_points() if kk == k]) / self.tyres[k].kz
                v += 0.5 * self.tyres[k].kz * (d0 + d[t]) ** 2
            return v

        self._V = V
        K += self._hess(V)
        # dampers
        Jd = self._jac(self._deflections)
        for t, (k, _, _) in enumerate(self._tyre_points()):
            Cm += self.tyres[k].cz * np.outer(Jd[t], Jd[t])
        for k, a in enumerate(self.ax):
            ju = np.zeros(n)
            ju[self.i[f"u{k + 1}"]] = a.spring_spacing_m / 2
            Cm += 2 * a.D_Ns_per_m * np.outer(ju, ju)
        Cm[self.i["rho"], self.i["rho"]] += self.p["fifth_wheel"].get("roll_damping_Nms_per_rad", 0.0)
        if self.variant == "ks":
            self._ks_terms(Mm, K)
        return Mm, Cm, K

    def tilt_row(self):
        """d (the tank y axis's z component) / dq: the tank's roll, as gravity sees it."""
        return self._jac(lambda q: self.rot(q, "tank")[2, 1])

    def _ks_terms(self, Mm, K):
        """The kineto-static cg offset d = J s in the tank's y; its weight M g d y_z on the roll: the
        generalized force -M g d (dy_z/dq), s = (a_y + g y_z) / g."""
        L = self.liquid
        jt = self.tilt_row()
        y_t = self.rot(np.zeros(self.n), "tank")[:, 1]
        Ja = self._jac(lambda q: self.point(q, "tank", self.T0)) if self.drive == "accelerometer" else self._planar_jac()
        a_row = y_t @ Ja  # a_y = a_row q''
        Mm += L.M * L.J * np.outer(jt, a_row)
        K += L.M * L.J * G * np.outer(jt, jt)

    def _planar_jac(self):
        """The tank origin's lateral displacement through the planar coordinates only (y1, psi1, gam)."""
        J = self._jac(lambda q: self.point(q, "tank", self.T0))
        keep = np.zeros(self.n)
        for nm in ("y1", "psi1", "gam"):
            keep[self.i[nm]] = 1.0
        return J * keep

    # --- parked: pinned contacts ------------------------------------------------------------------------
    def parked(self, pin="group"):
        """(M, C, K) reduced to the coordinates the pinned contacts leave, and the map N (q = N r); ``pin``:
        ``group`` each axle group's mean contact point, ``tyre`` every tyre's contact point."""
        Mm, Cm, K = self.matrices()
        pts = self._tyre_points()
        Jcy = self._jac(lambda q: self._contacts(q)[:, 1])
        if pin == "tyre":
            A = Jcy
        else:
            groups = list(dict.fromkeys(a.group for a in self.ax))
            A = np.array([np.mean([Jcy[t] for t, (k, _, _) in enumerate(pts) if self.ax[k].group == g], axis=0)
                          for g in groups])
        N = null_space(A, rcond=1e-8)  # (A's rows: central differences, exact to ~1e-10; tyres of an axle alike)
        return N.T @ Mm @ N, N.T @ Cm @ N, N.T @ K @ N, N

    def parked_frequencies_hz(self, pin="group"):
        Mr, _, Kr, N = self.parked(pin)
        w2, V = eig(Kr, Mr)
        w2 = np.real(w2)
        o = np.argsort(w2)
        return np.sqrt(np.maximum(w2[o], 0.0)) / (2 * math.pi), N @ np.real(V[:, o])

    # --- parked: the tyres' standstill slip as lateral dampers ----------------------------------------
    def parked_damped(self, v_min):
        """The parked vehicle's oscillatory modes, lowest first (:class:`ParkedMode` list), with no contact
        pinned: each tyre's lateral force and aligning moment from its contact point's lateral velocity
        v_lat over ``v_min`` (m/s), Fy = -C v_lat / v_min, Mz = N v_lat / v_min (the tyres' ``C``, ``N``; a
        wheel at rest has no heading term in its slip), with the suspension, fifth wheel, vertical tyre and
        pendulum damping of :meth:`matrices`: the eigenvalues of the first-order form of (M, C, K)."""
        Mm, Cm, K = self.matrices()
        Cl, _, _ = self.lateral(v_min)  # its K part is the heading term, which a wheel at rest does not have
        n = self.n
        A = np.block([[np.zeros((n, n)), np.eye(n)],
                      [-np.linalg.solve(Mm, K), -np.linalg.solve(Mm, Cm + Cl)]])
        lam = np.linalg.eigvals(A)
        lam = lam[lam.imag > 1e-6]
        lam = lam[np.argsort(lam.imag)]
        return [ParkedMode(float(l.imag / (2 * math.pi)), float(abs(l) / (2 * math.pi)), float(-l.real / abs(l)))
                for l in lam]

    # --- at speed ---------------------------------------------------------------------------------------
    def lateral(self, U):
        """The tyres' lateral forces and aligning moments as (C_lat, K_lat, B): Q = -C_lat q' - K_lat q + B
        delta (delta the steered axles' road-wheel angle)."""
        n = self.n
        Cl, Kl, B = np.zeros((n, n)), np.zeros((n, n)), np.zeros(n)
        pts = self._tyre_points()
        Jc = self._jac(lambda q: self._contacts(q)[:, 1])
        for t, (k, _, _) in enumerate(pts):
            fr = f"axle{k + 1}"
            Jpsi = self._jac(lambda q, fr=fr: self.rot(q, fr)[1, 0])  # the wheel's heading (small)
            Jw = self._wjac(fr)[2]  # its yaw rate
            C, Nn = self.tyres[k].C, self.tyres[k].N
            # alpha = Jc q' / U - Jpsi q - delta;  Fy = -C alpha at the contact;  Mz = N alpha about z
            Cl += np.outer(Jc[t], C * Jc[t] / U) - np.outer(Jw, Nn * Jc[t] / U)
            Kl += -np.outer(Jc[t], C * Jpsi) + np.outer(Jw, Nn * Jpsi)
            if self.ax[k].steer:
                B += C * Jc[t] - Nn * Jw
        return Cl, Kl, B

    def load_rows(self):
        """Per axle: the left-minus-right and total load change rows (N per unit q, q') from the tyres'
        deflections: (dl_k, dl_rate_k), and the static loads F0."""
        pts = self._tyre_points()
        Jd = self._jac(self._deflections)
        n = self.n
        D, Dr = np.zeros((self.n_ax, n)), np.zeros((self.n_ax, n))
        for t, (k, y, _) in enumerate(pts):
            sg = 1.0 if y > 0 else -1.0
            D[k] += sg * self.tyres[k].kz * Jd[t]
            Dr[k] += sg * self.tyres[k].cz * Jd[t]
        return D, Dr

    def simulate(self, U, t, delta, a_rigid=None):
        """The response to the road-wheel angle ``delta`` (rad) sampled at ``t`` (uniform step): q(t),
        q'(t) and the LTR (sum over axles |F_left - F_right| / total load)."""
        Mm, Cm, K = self.matrices()
        Cl, Kl, B = self.lateral(U)
        C, Kt = Cm + Cl, K + Kl
        n = self.n
        Minv = np.linalg.inv(Mm)
        A = np.block([[np.zeros((n, n)), np.eye(n)], [-Minv @ Kt, -Minv @ C]])
        Bs = np.concatenate([np.zeros(n), Minv @ B])[:, None]
        dt = t[1] - t[0]
        x = np.zeros(2 * n)
        X = np.empty((len(t), 2 * n))
        Ad, Bd, *_ = cont2discrete((A, Bs, np.eye(2 * n), np.zeros((2 * n, 1))), dt, method="zoh")
        for j in range(len(t)):
            X[j] = x
            x = Ad @ x + Bd[:, 0] * delta[j]
        q, qd = X[:, :n], X[:, n:]
        D, Dr = self.load_rows()
        dl = q @ D.T + qd @ Dr.T  # per axle: (F_left - F_right) change, N
        ltr = np.abs(dl).sum(1) / self.F0.sum()
        return q, qd, ltr


def bodies_from_model(model, data, axle_names, unit_of):
    """The vehicle's bodies as built (inputs of the model, read once): the tractor's and the trailer's
    sprung bodies, and each axle with its wheels and steer bodies about their common cg, at rest
    (``mj_forward`` already called); ``unit_of``: axle name -> its unit."""
    def subtree(name):
        b0 = model.body(name).id
        ids, grow = [b0], True
        while grow:
            new = [i for i in range(model.nbody) if i not in ids and model.body_parentid[i] in ids and model.body(i).name != "trailer"]
            grow = bool(new)
            ids += new
        return ids

    def body(frame, ids):
        mt = float(sum(model.body_mass[i] for i in ids))
        c = sum(model.body_mass[i] * data.xipos[i] for i in ids) / mt
        I = np.zeros((3, 3))
        for i in ids:
            R = data.ximat[i].reshape(3, 3)
            r = data.xipos[i] - c
            I += R @ np.diag(model.body_inertia[i]) @ R.T + model.body_mass[i] * (r @ r * np.eye(3) - np.outer(r, r))
        return Body(frame, mt, np.array(c, float), I)

    out = [body("tractor", [model.body("tractor").id]), body("trailer", [model.body("trailer").id])]
    for k, nm in enumerate(axle_names):
        out.append(body(f"axle{k + 1}", subtree(nm)))
    return out


def simulate_tyres(model: RollYaw, U, t, delta, tyre, relax_length=None, kz=None, cz=None):
    """The response with nonlinear tyres: ``tyre(alpha, fz, left) -> (fy, mz)`` per tyre (arrays; the Magic
    Formula, pure side slip, ``left`` the tyres on the vehicle's left, for a file fitted to one side), at the tyre's load Fz = F0 + kz ddelta + cz ddelta' (>= 0: a
    tyre can lift), its slip angle relaxed over ``relax_length(fz)`` (m; None: no lag), and the springs'
    K1 e + K2 e^5 with e = (s/2) sin u. The kinematics and the liquid stay the linear model's. Returns q, q', the per-axle side loads (left, right; N) and the LTR."""
    from scipy.integrate import solve_ivp

    Mm, Cm, K = model.matrices()
    n = model.n
    Minv = np.linalg.inv(Mm)
    pts = model._tyre_points()
    nt = len(pts)
    Jc = model._jac(lambda q: model._contacts(q)[:, 1])
    Jd = model._jac(model._deflections)
    Jpsi = np.stack([model._jac(lambda q, k=k: model.rot(q, f"axle{k + 1}")[1, 0]) for k, _, _ in pts])
    Jw = np.stack([model._wjac(f"axle{k + 1}")[2] for k, _, _ in pts])
    axle = np.array([k for k, _, _ in pts])
    left = np.array([y > 0 for _, y, _ in pts])
    steer = np.array([model.ax[k].steer for k in axle], float)
    ntyre = np.bincount(axle)
    F0 = model.F0[axle] / ntyre[axle]
    kzs = np.array([model.tyres[k].kz for k in axle])
    czs = np.array([model.tyres[k].cz for k in axle])
    dt = t[1] - t[0]

    def loads(q, qd):
        return np.maximum(F0 + kzs * (Jd @ q) + czs * (Jd @ qd), 0.0)

    # the springs' K2 e^5 (eq. 4.21) and the exact sin/cos of the roll: what K's linear K1 part leaves out
    iu = np.array([model.i[f"u{k + 1}"] for k in range(model.n_ax)])
    hs = np.array([a.spring_spacing_m / 2 for a in model.ax])
    k1 = np.array([a.K1_N_per_m for a in model.ax])
    k2 = np.array([a.K2_N_per_m5 for a in model.ax])

    def springs(q):
        u = q[iu]
        e = hs * np.sin(u)
        Q = np.zeros(n)
        Q[iu] = -2 * (k1 * e + k2 * e**5) * hs * np.cos(u) + 2 * k1 * hs * hs * u
        return Q

    def rhs(tt, x):
        q, qd, a = x[:n], x[n:2 * n], x[2 * n:]
        d = np.interp(tt, t, delta)
        fz = loads(q, qd)
        ag = (Jc @ qd) / U - Jpsi @ q - steer * d
        if relax_length is None:
            a_eff, da = ag, np.zeros(nt)
        else:
            sig = np.maximum(relax_length(fz), 1e-3)
            a_eff, da = a, U / sig * (ag - a)
        fy, mz = tyre(a_eff, fz, left)
        Q = Jc.T @ fy + Jw.T @ mz + springs(q)
        qdd = Minv @ (Q - Cm @ qd - K @ q)
        return np.concatenate([qd, qdd, da])

    x0 = np.zeros(2 * n + nt)
    sol = solve_ivp(rhs, (t[0], t[-1]), x0, t_eval=t, max_step=dt, rtol=1e-7, atol=1e-9)
    X = sol.y.T
    q, qd = X[:, :n], X[:, n:2 * n]
    fz = np.maximum(F0 + (q @ Jd.T) * kzs + (qd @ Jd.T) * czs, 0.0)
    side = np.zeros((len(t), model.n_ax, 2))
    for j in range(nt):
        side[:, axle[j], 0 if left[j] else 1] += fz[:, j]
    ltr = np.abs(side[..., 0] - side[..., 1]).sum(1) / side.sum((1, 2))
    return q, qd, side, ltr
