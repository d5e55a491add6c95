"""MJCF of a tractor-semitrailer, generated from a vehicle parameter file (thesis chapter 4).

``python -m tankmj.vehicle.mjcf`` rewrites ``mjcf/tractor_semitrailer.xml`` (and
``mjcf/scene.xml``, which includes it, Menagerie style) from the thesis vehicle;
a test checks that the committed file is what the generator makes.

Structure (ISO 8855 axes: x forward, y left, z up; metres, kilograms):

- ``tractor``: free joint; its frame at the sprung-mass cg.
- ``axle1`` .. ``axleN`` (the vehicle file's ``[[axles]]``, front to rear, on the tractor or the
  trailer): each a body at
  its roll centre under its sprung mass, with a slide joint along z (bounce)
  and a hinge about x (roll about the roll centre); suspension forces (eq.
  4.21) are applied by the simulation, not by MJCF springs.
- wheels: per axle side one wheel body (a dual pair spins together; its two tyres have their own
  contact points, tankmj.vehicle.physics) with a hinge
  about y (spin); axle 1's wheels sit in ``steer`` bodies with a hinge about z.
  A ``hub`` site at each wheel centre sits on the wheel's parent (axle or
  steer body), so it carries the wheel plane's heading without the spin.
- ``trailer``: child of the tractor at the fifth wheel (kingpin), hinges about
  z (articulation, free), y (pitch, free) and x (roll: damping here, the
  spring of Table 5.4 with optional lash and separation computed by tankmj.vehicle.physics). The fifth wheel's translational
  compliance (2e7 N/m) is not modelled: the coupling is rigid in translation.
- ``liquid``: child of the trailer at the tank origin (bottom of the tank's
  mid-length section); its inertial frame (cg, principal inertia) is updated
  from the liquid table every step. It is compiled with a non-zero inertial
  offset and a non-identity inertial frame so that MuJoCo keeps honouring
  ``body_ipos`` and ``body_iquat`` writes (DESIGN.md). Sensors at the tank origin (accelerometer, gyro,
  angular acceleration) and at the trailer's roll centre (``trailer_roll_centre``: linear acceleration)
  drive the liquid.

Geoms are visual only (contype = conaffinity = 0): tyre forces are computed.
"""

from __future__ import annotations

from pathlib import Path

from .params import Params, load_vehicle
from ..units import G



def _f(*v):
    return " ".join(f"{x:.6g}" for x in v)


WHEEL_MASS_PER_TIRE_KG = 1.0  # assumed: a token mass for the wheel bodies (their spin inertia is Table 5.5's); the rest of
#                               the unsprung mass is on the axle, so the axle and wheels together keep Table 5.5's mass


def _axle_xml(name, x, z_rc, h_rc, r, track, spring_spacing, mass, roll_inertia, spin_inertia, n_tires, steer, indent):
    """An axle body at its roll centre with its two wheel sides: ``z_rc`` is the roll centre in the sprung body's
    frame, ``h_rc`` its height above the ground, ``r`` the loaded tyre radius; ``mass`` is the axle's unsprung mass
    (Table 5.5), shared with its wheel (and steer) bodies."""
    pad = " " * indent
    zw = r - h_rc  # wheel centre relative to the roll centre
    mass = mass - WHEEL_MASS_PER_TIRE_KG * 2 * n_tires - (2.0 if steer else 0.0)
    iyy = mass * (track / 2) ** 2 * 0.5 + roll_inertia  # assumed pitch/yaw inertia of the axle beam
    lines = [
        f'{pad}<body name="{name}" pos="{_f(x, 0, z_rc)}">',
        f'{pad}  <joint name="{name}_bounce" type="slide" axis="0 0 1"/>',
        f'{pad}  <joint name="{name}_roll" type="hinge" axis="1 0 0"/>',
        f'{pad}  <inertial pos="{_f(0, 0, zw)}" mass="{mass:.6g}" diaginertia="{_f(roll_inertia, iyy, iyy)}"/>',
        f'{pad}  <geom type="capsule" fromto="{_f(0, -track / 2, zw, 0, track / 2, zw)}" size="0.06" rgba="0.3 0.3 0.3 1"/>',
        f'{pad}  <site name="{name}_spring_left" pos="{_f(0, spring_spacing / 2, zw)}"/>',
        f'{pad}  <site name="{name}_spring_right" pos="{_f(0, -spring_spacing / 2, zw)}"/>',
        f'{pad}  <site name="{name}_center" pos="{_f(0, 0, zw)}"/>',
    ]
    for side, y in (("left", track / 2), ("right", -track / 2)):
        wheel = [
            f'<body name="{name}_wheel_{side}" pos="{_f(0, 0, 0) if steer else _f(0, y, zw)}">',
            f'  <joint name="{name}_spin_{side}" type="hinge" axis="0 1 0"/>',
            f'  <inertial pos="0 0 0" mass="{WHEEL_MASS_PER_TIRE_KG * n_tires:.6g}" diaginertia="{_f(spin_inertia * n_tires / 2, spin_inertia * n_tires, spin_inertia * n_tires / 2)}"/>',
            f'  <geom class="tire" size="{_f(r, 0.14 * n_tires)}"/>',
            "</body>",
        ]
        if steer:
            lines.append(f'{pad}  <body name="{name}_steer_{side}" pos="{_f(0, y, zw)}">')
            lines.append(f'{pad}    <joint name="{name}_steer_{side}" type="hinge" axis="0 0 1" range="-0.6 0.6"/>')
            lines.append(f'{pad}    <site name="{name}_hub_{side}" pos="0 0 0"/>')
            lines.append(f'{pad}    <inertial pos="0 0 0" mass="1" diaginertia="0.5 0.5 0.5"/>  <!-- assumed: token steer knuckle -->')
            lines += [f"{pad}    {w}" for w in wheel]
            lines.append(f"{pad}  </body>")
        else:
            lines.append(f'{pad}  <site name="{name}_hub_{side}" pos="{_f(0, y, zw)}"/>')
            lines += [f"{pad}  {w}" for w in wheel]
    lines.append(f"{pad}</body>")
    return lines


def _axle_args(a, unit_height):
    return dict(name=a.name, x=a.x_m, z_rc=a.roll_center_height_m - unit_height, h_rc=a.roll_center_height_m,
                r=a.loaded_tire_radius_m, track=a.tire_track_m, spring_spacing=a.spring_spacing_m,
                mass=a.unsprung_mass_kg, roll_inertia=a.roll_inertia_kgm2, spin_inertia=a.wheel_spin_inertia_kgm2,
                n_tires=a.tires_per_side, steer=a.steer)


def generate(p: Params | None = None, liquid_mass_kg: float = 33107.0, liquid_cg_z_m: float = 0.587) -> str:
    """MJCF text of the vehicle, its axles looped over the vehicle file's ``[[axles]]``. The liquid body
    starts as a placeholder of ``liquid_mass_kg`` at ``liquid_cg_z_m`` above the tank origin (defaults: T3
    half full at 1384.7 kg/m3); the simulation sets its mass, cg and inertia before the first step. Its
    inertia is compiled with off-diagonal terms (a non-identity inertial frame), so that MuJoCo keeps
    honouring ``body_iquat`` writes (``body_sameframe`` 0, DESIGN.md)."""
    p = p or load_vehicle()
    t, s, fw = p["tractor"], p["semitrailer"], p["fifth_wheel"]
    h1 = t["cg_height_m"]
    x_kp = -fw["tractor_cg_to_fifth_wheel_m"]
    z_kp = fw["height_m"] - h1
    x_tank = s["tank_x_from_kingpin_m"]
    z_tank = s["tank_bottom_height_m"] - fw["height_m"]
    trailer_x = [a.x_m for a in p.axles if a.unit == "trailer"]
    L = []
    L.append('<mujoco model="tractor_semitrailer">')
    L.append(f'  <!-- generated by tankmj.vehicle.mjcf from "{p.name}"; do not edit: regenerate -->')
    L.append('  <compiler angle="radian" autolimits="true"/>')
    L.append('  <option timestep="0.002" integrator="implicitfast"/>')
    L.append("  <default>")
    L.append('    <geom contype="0" conaffinity="0"/>')
    L.append('    <default class="tire"><geom type="cylinder" euler="1.5708 0 0" rgba="0.1 0.1 0.1 1"/></default>')
    L.append("  </default>")
    L.append("  <worldbody>")
    L.append(f'    <body name="tractor" pos="{_f(0, 0, h1)}">')
    L.append('      <freejoint name="tractor_free"/>')
    L.append(f'      <inertial pos="0 0 0" mass="{t["sprung_mass_kg"]:.6g}" diaginertia="{_f(t["Ixx_kgm2"], t["Iyy_kgm2"], t["Izz_kgm2"])}"/>')
    front = max(a.x_m for a in p.axles if a.unit == "tractor")
    cab = t.get("cab_length_m", 2.4)
    L.append(f'      <geom type="box" size="{_f(cab / 2, t.get("width_m", 2.5) / 2, 0.6)}" pos="{_f(front + 1.0 - cab / 2, 0, 0.6)}" rgba="0.7 0.1 0.1 1"/>')
    L.append('      <site name="tractor_cg" pos="0 0 0"/>')
    for a in p.axles:
        if a.unit == "tractor":
            L += _axle_xml(**_axle_args(a, h1), indent=6)
    L.append(f'      <body name="trailer" pos="{_f(x_kp, 0, z_kp)}">')
    L.append('        <joint name="fifth_wheel_yaw" type="hinge" axis="0 0 1"/>')
    L.append('        <joint name="fifth_wheel_pitch" type="hinge" axis="0 1 0"/>')
    # the roll spring (with lash and separation) is computed (tankmj.vehicle.physics); the damping stays implicit
    L.append(f'        <joint name="fifth_wheel_roll" type="hinge" axis="1 0 0" damping="{fw.get("roll_damping_Nms_per_rad", 0.0):.6g}"/>')
    L.append(f'        <inertial pos="{_f(-s["cg_to_fifth_wheel_m"], 0, s["cg_height_empty_m"] - fw["height_m"])}" mass="{s["sprung_mass_empty_kg"]:.6g}" diaginertia="{_f(s["Ixx_kgm2"], s["Iyy_kgm2"], s["Izz_kgm2"])}"/>')
    L.append('        <site name="kingpin" pos="0 0 0"/>')
    L.append(f'        <site name="trailer_cg" pos="{_f(-s["cg_to_fifth_wheel_m"], 0, s["cg_height_empty_m"] - fw["height_m"])}"/>')
    # the trailer's axle group's roll centre (midway between its axles, at their mean roll-centre height): the
    # kineto-static liquid's rigid-body drive reads its lateral acceleration (tankmj.vehicle.physics)
    rc = [a.roll_center_height_m for a in p.axles if a.unit == "trailer"]
    L.append(f'        <site name="trailer_roll_centre" pos="{_f(0.5 * (min(trailer_x) + max(trailer_x)), 0, sum(rc) / len(rc) - fw["height_m"])}"/>')
    length = s.get("length_m", -min(trailer_x) + 2.0)
    L.append(f'        <geom type="box" size="{_f(length / 2, s.get("width_m", 2.44) / 2, 0.1)}" pos="{_f(1.0 - length / 2, 0, 0)}" rgba="0.5 0.5 0.55 1"/>')
    for a in p.axles:
        if a.unit == "trailer":
            L += _axle_xml(**_axle_args(a, fw["height_m"]), indent=8)
    L.append(f'        <body name="liquid" pos="{_f(x_tank, 0, z_tank)}">')
    L.append(f'          <inertial pos="{_f(0, 0, liquid_cg_z_m)}" mass="{liquid_mass_kg:.6g}" fullinertia="1000 100000 100000 10 0 0"/>')
    L.append('          <site name="tank_origin" pos="0 0 0"/>')
    L.append("        </body>")
    L.append("      </body>")
    L.append("    </body>")
    L.append("  </worldbody>")
    L.append("  <sensor>")
    L.append('    <accelerometer name="tank_accel" site="tank_origin"/>')
    L.append('    <accelerometer name="tractor_accel" site="tractor_cg"/>')
    L.append('    <accelerometer name="trailer_accel" site="trailer_cg"/>')
    L.append(f'    <accelerometer name="front_axle_accel" site="{p.axles[0].name}_center"/>')
    L.append('    <framequat name="tank_quat" objtype="site" objname="tank_origin"/>')
    # the liquid's drives (tankmj.vehicle.liquid_step.liquid_after_step): the tank's angular velocity (tank frame)
    # and angular acceleration (world frame), the trailer roll centre's acceleration (world frame, less gravity)
    L.append('    <gyro name="tank_gyro" site="tank_origin"/>')
    L.append('    <frameangacc name="tank_angacc" objtype="site" objname="tank_origin"/>')
    L.append('    <framelinacc name="trailer_rc_accel" objtype="site" objname="trailer_roll_centre"/>')
    L.append("  </sensor>")
    L.append("</mujoco>")
    return "\n".join(L) + "\n"


SCENE = """<mujoco model="tractor_semitrailer scene">
  <include file="tractor_semitrailer.xml"/>
  <visual><headlight diffuse="0.6 0.6 0.6" ambient="0.3 0.3 0.3"/></visual>
  <worldbody>
    <light pos="0 0 30" dir="0 0 -1" directional="true"/>
    <geom name="road" type="plane" size="500 50 0.1" rgba="0.35 0.35 0.35 1" contype="0" conaffinity="0"/>
  </worldbody>
</mujoco>
"""


def write(folder: Path | str = Path(__file__).resolve().parents[2] / "mjcf"):
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "tractor_semitrailer.xml").write_text(generate())
    (folder / "scene.xml").write_text(SCENE)


if __name__ == "__main__":
    write()
