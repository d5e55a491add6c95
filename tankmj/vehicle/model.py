"""The coupled vehicle: one class owns the MuJoCo model and data of a tractor-semitrailer (thesis chapter 4).

The layout comes from the vehicle file (:mod:`tankmj.vehicle.params`, one ``[[axles]]`` table per axle);
ids are resolved by name once into :class:`tankmj.vehicle.physics.Index`; the force laws are
:mod:`tankmj.vehicle.physics`'s compiled kernel. A vehicle holds the kernel's structures of one slot
(:class:`~tankmj.vehicle.physics.Params`, :class:`~tankmj.vehicle.physics.Inputs`,
:class:`~tankmj.vehicle.physics.State`, :class:`~tankmj.vehicle.physics.Tables`); it is stepped by the
run loop (:mod:`tankmj.sim.kernel`, :class:`tankmj.sim.slots.Slots`), which loads them into its slots.

- Tyres: each axle's ``property_file`` (the vehicle file's ``[tire]`` default, or a scenario's
  ``tire_file``), its unloaded radius set so that Table 5.5's loaded radius is the radius at the file's
  nominal load (``r0 = r_loaded + FNOMIN / Kz``); mirrored on the side opposite the file's TYRESIDE.
- Suspensions: preloaded by the static equilibrium of the printed geometry (:mod:`tankmj.vehicle.statics`,
  updated with the cargo), so the vehicle starts at its printed ride heights.
- Liquid: ``liquid`` is a :class:`tankmj.liquid.table.LiquidTable` (or None for solid cargo, whose
  static cg and inertia :meth:`set_cargo` writes).
"""

from __future__ import annotations

import copy
import math

import mujoco
import numpy as np

from ..errors import TankmjError
from ..liquid.models import LiquidDrive, LiquidModel
from . import liquid_step as L
from . import physics as P
from .layout import SIDES, WheelLayout
from .magic_formula import C, coef_vector
from .mjcf import generate
from .params import Params, load_vehicle
from .statics import static_loads
from .tire import TireParams, load_tire

SPIN_EPS = 0.5  # rad/s, assumed: brake torque ramps from 0 to full over +-0.5 rad/s of wheel spin (no chatter at lock)


def table_arrays(t):
    """(P, Q, 1/dP, 1/dQ, C) of a liquid table (its public array view)."""
    a = t.arrays()
    return a.P, a.Q, a.iP, a.iQ, a.C


_MODELS: dict = {}  # MJCF text -> its compiled MjModel (never handed out: each vehicle gets its own copy)
_MODELS_MAX = 8
_COEFS: dict = {}  # id(TireParams) -> (the tyre, its coef_vector): a .tir file is read-only once read


def compiled_model(xml: str) -> mujoco.MjModel:
    """A compiled MjModel of the MJCF ``xml``: a copy (``mj_copyModel``, every field equal) of the one this
    process compiled first for that text, so a batch's runs of one vehicle file compile it once (a copy costs
    half a compile). The caller owns the copy (a run writes its cargo and time step into it)."""
    m = _MODELS.get(xml)
    if m is None:
        if len(_MODELS) >= _MODELS_MAX:
            _MODELS.pop(next(iter(_MODELS)))
        m = _MODELS[xml] = mujoco.MjModel.from_xml_string(xml)
    return copy.copy(m)


def _coef(tire: TireParams) -> np.ndarray:
    """``coef_vector(tire)`` (a copy), computed once per tyre object (the shipped files' are cached objects)."""
    c = _COEFS.get(id(tire))
    if c is None or c[0] is not tire:
        if len(_COEFS) >= 64:
            _COEFS.clear()
        c = _COEFS[id(tire)] = (tire, coef_vector(tire))
    return c[1].copy()


def _one(a, dtype=float):
    return np.ascontiguousarray(np.asarray(a, dtype=dtype)[None])


def _id(m, kind, name: str) -> int:
    i = mujoco.mj_name2id(m, kind, name)
    if i < 0:  # pragma: no cover - the MJCF generator names every element
        raise TankmjError("mjcf", f"{name!r} is not in the model")
    return int(i)


def _qpos(m, joint: str) -> int:
    return int(m.jnt_qposadr[m.joint(joint).id])


def _dof(m, joint: str) -> int:
    return int(m.jnt_dofadr[m.joint(joint).id])


class Vehicle:
    """The tractor-semitrailer in MuJoCo with computed tyre, suspension, steering and liquid forces."""

    def __init__(self, params: Params | None = None, *, liquid=None, timestep_s=2e-3, relax: bool | None = None,
                 tire_file: str | None = None, tire: TireParams | None = None):
        """``tire_file`` puts every axle on that .tir file (a scenario's ``tire_file``); ``tire`` on that
        :class:`TireParams` (e.g. a modified copy, for tests and studies)."""
        self.p = params or load_vehicle()
        if tire_file is not None:
            self.p = self.p.with_tire(tire_file)
        axles = self.p.axles
        self.layout = WheelLayout.of(self.p)
        self.axle_names, self.axle_unit = self.layout.axle_names, self.layout.axle_unit
        self.wheel_names = self.layout.wheel_names
        self.tires: list[TireParams] = [tire or load_tire(a.tire_file, self.p.folder) for a in axles]
        self.model = compiled_model(generate(self.p))
        self.model.opt.timestep = timestep_s
        self.data = mujoco.MjData(self.model)
        self.liquid = liquid
        self.slosh = None  # the dynamic liquid's modes (set_slosh), None: kineto-static
        self.liquid_model = LiquidModel.KINETO_STATIC
        self.equivalent = None  # the equivalent model's liquid body it carries (set_liquid_body), None: the table's frozen inertia
        self.liquid_drive = LiquidDrive.TANK_ACCELEROMETER
        m = self.model
        lay = self.layout
        self.wheel_axle = lay.wheel_axle
        self.wheel_sign = np.where(lay.wheel_side == 0, 1.0, -1.0)
        sides = [(axles[k].name, SIDES[i]) for k, i in zip(lay.wheel_axle, lay.wheel_side)]  # each wheel's (axle, side)
        self.hub_site = np.array([_id(m, mujoco.mjtObj.mjOBJ_SITE, f"{a}_hub_{sd}") for a, sd in sides])
        # the body carrying each hub site (axle or steer knuckle): it moves with the wheel but does not spin,
        # so its velocity at the contact point is the hub's ground velocity
        self.hub_body = m.site_bodyid[self.hub_site]
        self.wheel_body = np.array([_id(m, mujoco.mjtObj.mjOBJ_BODY, f"{a}_wheel_{sd}") for a, sd in sides])
        self.spin_dof = np.array([_dof(m, f"{a}_spin_{sd}") for a, sd in sides])
        self.liquid_body = _id(m, mujoco.mjtObj.mjOBJ_BODY, "liquid")
        if m.body_sameframe[self.liquid_body] != 0:  # pragma: no cover - guarded by the MJCF generator
            raise TankmjError("mjcf", "the liquid body was compiled with sameframe set: its inertia writes would be ignored")
        self.accel_adr = int(m.sensor_adr[m.sensor("tank_accel").id])
        relax_ok = all(t.has_relaxation for t in self.tires)
        self.relax = relax_ok if relax is None else bool(relax)
        if self.relax and not relax_ok:
            bad = next(t for t in self.tires if not t.has_relaxation)
            raise TankmjError("relax", f"{bad.source} gives no relaxation lengths (PTX1, PTY1, PTY2)")
        self.index, tyre_axle = self._index()
        self.n_tyres = self.index.tyre_count
        # tyre coefficients per axle, the unloaded radius from Table 5.5's loaded radius at the nominal load
        coef = np.array([_coef(t) for t in self.tires])
        for k, a in enumerate(axles):
            kz = coef[k, C.VERTICAL_STIFFNESS] * coef[k, C.LCZ]
            coef[k, C.UNLOADED_RADIUS] = a.loaded_tire_radius_m + coef[k, C.FNOMIN] * coef[k, C.LFZO] / kz
        self.r0 = coef[:, C.UNLOADED_RADIUS].copy()  # per axle, m
        self.fz_max = np.array([(t.fz_range or (0.0, math.inf))[1] for t in self.tires])  # N per tyre, the files FZMAX
        self.params = self._params(coef[tyre_axle].T, timestep_s)
        self._plate_half_width = self.p["fifth_wheel"].get("plate_half_width_m")
        n_w, n_s = len(lay.wheel_names), len(self.index.steer_q)
        self.inputs = P.new_inputs(1, n_w)
        self.state = P.new_state(1, n_w, n_s)
        self.tables = self._tables()
        self.set_cargo(0.0, np.zeros(3), np.ones(6) * 1e-6 * np.array([1, 1, 1, 0, 0, 0]))

    def _index(self) -> tuple[P.Index, np.ndarray]:
        """The kernel's :class:`~tankmj.vehicle.physics.Index` of this model, and each tyre's axle. Tyres:
        duals at +/- half the dual spacing along the spin axis; mirrored where the file's side differs."""
        m, axles, lay = self.model, self.p.axles, self.layout
        start, count, offset, mirror, tyre_axle = [], [], [], [], []
        for k, i in zip(lay.wheel_axle, lay.wheel_side):
            a, side = axles[k], self.tires[k].tyre_side
            start.append(len(offset))
            count.append(a.tires_per_side)
            offs = [0.0] if a.tires_per_side == 1 else [a.dual_spacing_m / 2, -a.dual_spacing_m / 2]
            fitted = "right" if side and side.upper() == "RIGHT" else "left"  # LEFT, SYMMETRIC, UNKNOWN: as fitted
            for o in offs:
                offset.append(o)
                mirror.append(int(SIDES[i] != fitted))
                tyre_axle.append(k)
        steer = [(w, f"{axles[k].name}_steer_{SIDES[i]}") for w, (k, i) in enumerate(zip(lay.wheel_axle, lay.wheel_side))
                 if axles[k].steer]
        a64 = lambda v: np.asarray(v, dtype=np.int64)  # noqa: E731
        ix = P.Index(hub_site=a64(self.hub_site), hub_body=a64(self.hub_body), wheel_body=a64(self.wheel_body),
                     spin_dof=a64(self.spin_dof), wheel_axle=a64(lay.wheel_axle), tyre_start=a64(start),
                     tyre_count=a64(count), tyre_offset=np.asarray(offset, float), tyre_mirror=a64(mirror),
                     bounce_q=a64([_qpos(m, f"{a.name}_bounce") for a in axles]),
                     roll_q=a64([_qpos(m, f"{a.name}_roll") for a in axles]),
                     bounce_d=a64([_dof(m, f"{a.name}_bounce") for a in axles]),
                     roll_d=a64([_dof(m, f"{a.name}_roll") for a in axles]),
                     steer_q=a64([_qpos(m, n) for _, n in steer]), steer_d=a64([_dof(m, n) for _, n in steer]),
                     steer_wheel=a64([w for w, _ in steer]), fw_roll_q=_qpos(m, "fifth_wheel_roll"),
                     fw_roll_d=_dof(m, "fifth_wheel_roll"), accel=self.accel_adr, liquid_body=int(self.liquid_body),
                     tank_site=int(m.sensor_objid[m.sensor("tank_accel").id]), relax=int(self.relax),
                     gyro=int(m.sensor_adr[m.sensor("tank_gyro").id]), angacc=int(m.sensor_adr[m.sensor("tank_angacc").id]),
                     rc_accel=int(m.sensor_adr[m.sensor("trailer_rc_accel").id]),
                     rc_site=_id(m, mujoco.mjtObj.mjOBJ_SITE, "trailer_roll_centre"))
        return ix, np.array(tyre_axle)

    def _params(self, coef, timestep_s) -> P.Params:
        axles, lay = self.p.axles, self.layout
        fw, sr = self.p["fifth_wheel"], self.p["steering"]
        n_t = coef.shape[1]
        if n_t > P.TYRES_MAX:
            raise TankmjError("axles", f"{self.p.name} has {n_t} tyres; the kernel takes at most {P.TYRES_MAX}")
        prm = P.new_params(1, len(axles), len(lay.wheel_names))
        prm.tyre["coef"][0, :, :n_t] = coef
        for f, v in (("k1", [a.K1_N_per_m for a in axles]), ("k2", [a.K2_N_per_m5 for a in axles]),
                     ("damping", [a.D_Ns_per_m for a in axles]), ("half_spacing", [a.spring_spacing_m / 2 for a in axles]),
                     ("aux_roll", [a.auxiliary_roll_stiffness_Nm_per_rad for a in axles]),
                     ("brake_gain", np.repeat([a.brake_gain_Nm_per_Pa for a in axles], 2)),
                     ("steer_kp", sr["servo_stiffness_Nm_per_rad"]), ("steer_kd", sr["servo_damping_Nms_per_rad"]),
                     ("steer_ki", sr["servo_integral_Nm_per_rad_s"]),
                     ("steer_compliance", sr.get("compliance_rad_per_Nm", 0.0)),
                     ("fw_k", fw["roll_stiffness_Nm_per_rad"]), ("fw_lash", math.radians(fw.get("roll_lash_deg", 0.0))),
                     ("fw_limit", math.inf), ("spin_eps", SPIN_EPS), ("dt", timestep_s)):
            getattr(prm, f)[0] = v
        return prm

    def _tables(self) -> P.Tables:
        t = self.liquid
        if t is None:
            return P.Tables(P=np.zeros((1, 2)), Q=np.zeros((1, 2)), iP=np.ones((1, 1)), iQ=np.ones((1, 1)),
                            coef=np.zeros((1, 1, 1, 16, 10)), n_p=np.full(1, 2, np.int64), n_q=np.full(1, 2, np.int64),
                            use=np.zeros(1, np.int8))
        prm = self.params
        a = t.arrays()
        prm.p_max[0], prm.q_max[0] = a.p_max, a.q_max
        prm.p_shift[0] = getattr(t, "p_shift", 0.0)
        prm.sgn_p[0], prm.sgn_q[0] = a.sign_p, a.sign_q
        a = table_arrays(t)
        return P.Tables(P=_one(a[0]), Q=_one(a[1]), iP=_one(a[2]), iQ=_one(a[3]), coef=_one(a[4]),
                        n_p=np.full(1, len(a[0]), np.int64), n_q=np.full(1, len(a[1]), np.int64), use=np.ones(1, np.int8))

    # --- named views of the per-step arrays ---------------------------------------------------------------
    @property
    def steer_cmd(self) -> float:
        return float(self.inputs.steer[0])

    @steer_cmd.setter
    def steer_cmd(self, v):
        self.inputs.steer[0] = v

    @property
    def fz(self) -> np.ndarray:
        return self.state.diag[0, P.D_FZ]

    @property
    def tire_fx(self) -> np.ndarray:
        return self.state.diag[0, P.D_FX]

    @property
    def tire_fy(self) -> np.ndarray:
        return self.state.diag[0, P.D_FY]

    @property
    def kappa(self) -> np.ndarray:
        return self.state.diag[0, P.D_KAPPA]

    @property
    def alpha(self) -> np.ndarray:
        return self.state.diag[0, P.D_ALPHA]

    @property
    def brake_torque(self) -> np.ndarray:
        """Extra brake torque per wheel side (N m), a view the caller may write."""
        return self.inputs.brake_torque[0]

    @property
    def brake_pressure(self) -> np.ndarray:
        """Brake chamber pressure above push-out per wheel side (Pa), a view the caller may write."""
        return self.inputs.brake_p[0]

    @property
    def drive_torque(self) -> np.ndarray:
        return self.inputs.drive[0]

    @property
    def damping(self) -> np.ndarray:
        """Suspension damping per axle and spring (N s/m), a view."""
        return self.params.damping[0]

    @property
    def steer_angles(self) -> np.ndarray:
        """The road-wheel angles of the steered wheels now (rad)."""
        return self.data.qpos[self.index.steer_q]

    @property
    def liquid_state(self) -> np.ndarray:
        return self.state.liq[0]

    # --- cargo ----------------------------------------------------------------------------------
    def set_cargo(self, mass_kg, cg_m, inertia6):
        """Liquid body mass, cg (tank frame) and inertia (Ixx, Iyy, Izz, Ixy, Ixz, Iyz about the cg); the
        springs' preloads follow the new static equilibrium (and the plate's separation limit the new
        kingpin load)."""
        m = self.model
        m.body_mass[self.liquid_body] = mass_kg
        # body_subtreemass is a compile-time constant that mj_comPos divides by when it forms subtree_com:
        # keep it consistent with the new mass (mj_setConst would do it but resets qpos0)
        sub = m.body_mass.copy()
        for b in range(m.nbody - 1, 0, -1):
            sub[m.body_parentid[b]] += sub[b]
        m.body_subtreemass[:] = sub
        cg = np.asarray(cg_m, float)
        self._write_inertia(cg, np.asarray(inertia6, float))
        self.statics = static_loads(self.p, float(mass_kg), self.p["semitrailer"]["tank_x_from_kingpin_m"] + float(cg[0]))
        self.params.preload[0] = self.statics.spring_preload_N
        if self._plate_half_width is not None:
            self.params.fw_limit[0] = self._plate_half_width * self.statics.kingpin_load_N

    def _write_inertia(self, cg, I6):
        m, i = self.model, self.liquid_body
        xx, yy, zz, xy, xz, yz = I6
        w, V = np.linalg.eigh(np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]]))
        if np.linalg.det(V) < 0:
            V[:, 0] = -V[:, 0]
        q = np.empty(4)
        mujoco.mju_mat2Quat(q, V.ravel())
        m.body_ipos[i] = cg
        m.body_inertia[i] = np.maximum(w, 1e-6)
        m.body_iquat[i] = q

    # --- the liquid body and its drive ------------------------------------------------------------------
    def set_liquid_body(self, body, drive: LiquidDrive, use_body: bool = True):
        """The liquid body the kernel carries (docs/slosh.md "The liquid body"): ``body`` a
        :class:`tankmj.liquid.slosh_equivalent.LiquidBody` of the carried table's liquid (None: the table's
        frozen inertia), ``drive`` the kineto-static body force (:class:`~tankmj.liquid.models.LiquidDrive`),
        ``use_body`` False keeps the frozen inertia with a body given (the thesis's kineto-static model).
        Call after :meth:`set_cargo` (the rigid-body drive divides by the combination's mass)."""
        m = self.model
        x_tank = float(m.body_pos[self.liquid_body][0])  # the tank origin in the trailer's frame
        x_rc = float(m.site_pos[self.index.rc_site][0])
        L.set_liquid_body_params(self.params, 0, body, drive, use_body, float(m.body_mass.sum()), x_tank - x_rc)
        self.equivalent = body if (use_body and body is not None) else None
        self.liquid_drive = LiquidDrive(drive)

    # --- the dynamic liquid ---------------------------------------------------------------------------
    def set_slosh(self, modes, damping_ratio: float, reaction: bool = True):
        """Turn on the dynamic liquid (docs/slosh.md, "In the vehicle"): ``modes`` a
        :class:`tankmj.liquid.slosh.VehicleSlosh` of the carried table's tank and fill (a pair of mode records
        per compartment: the kernel's records are resized to its count); ``damping_ratio`` in [0, 1) for
        every mode. ``None`` turns it off (the kineto-static liquid). ``reaction``: the modes'
        relative-momentum reaction -m phi J s'' on the liquid body (on by default; off only to study its
        effect)."""
        prm = self.params
        if modes is None:
            prm.liquid_model[0] = self.liquid_model = LiquidModel.KINETO_STATIC
            self.slosh = None
            return
        z = float(damping_ratio)
        if not 0.0 <= z < 1.0:
            raise TankmjError("slosh_damping_ratio", f"must be in [0, 1), got {z:g}")
        n = modes.n_modes
        if n % 2 or n < 2:
            raise TankmjError("liquid_model", f"internal: slosh modes come in (x, y) pairs, got {n}")
        self.params = prm = P.with_modes(prm, n)  # the kernel's records hold this vehicle's count
        self.state = P.with_modes(self.state, n)
        prm.liquid_model[0] = self.liquid_model = LiquidModel.SLOSH
        L.set_slosh_params(prm, 0, modes, z, float(prm.dt[0]), reaction)
        self.slosh = modes

    # --- initial state ------------------------------------------------------------------------------
    def reset(self, speed_m_s: float):
        d = self.data
        mujoco.mj_resetData(self.model, d)
        mujoco.mj_forward(self.model, d)
        r0 = self.r0[self.wheel_axle]
        defl = np.maximum(r0 - d.site_xpos[self.hub_site][:, 2], 0.0)
        d.qvel[0] = speed_m_s
        d.qvel[self.spin_dof] = speed_m_s / (r0 - defl / 3.0)  # free rolling at the effective radius
        st = self.state
        for a in (st.tyre["slip"], st.steer_int, st.slosh, st.acc_prev, st.failed):
            a[0] = 0
        st.active[0] = 1
        mujoco.mj_forward(self.model, d)
