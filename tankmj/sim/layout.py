"""Where things are in a vehicle's MuJoCo arrays, for the records, the metrics and the log: the vehicle's
wheel layout (:class:`tankmj.vehicle.layout.WheelLayout`, the one derivation of axles and wheel sides)
plus the model addresses a record picks and the derived columns read (the same for every slot of one
MJCF)."""

from __future__ import annotations

import numpy as np

from ..vehicle.layout import WheelLayout
from .kernel.state import PICK_BODIES, PICK_MAT, PICK_POS, Picks


class Layout(WheelLayout):
    """A vehicle's wheel layout and its model's addresses: the accelerometers (``a_tractor``,
    ``a_trailer``, ``a_front_axle``, ``a_tank``: sensordata addresses), the yaw joint between the units
    (``yaw_q``), the steered wheels' joints (``steer_q``), the trailer's wheel hubs (``trailer_hubs``), the
    driven wheel sides (``drive_sides``, 1/0) and their unloaded radius ``r0`` (m), the trailer body and the
    :class:`~tankmj.sim.kernel.state.Picks` a record takes (``picks``; ``picks_with_wheels`` also the wheel
    bodies, for the log's 3D scene)."""

    def __init__(self, veh):
        super().__init__(veh.axle_names, veh.axle_unit)
        m = veh.model
        sensor = lambda nm: int(m.sensor_adr[m.sensor(nm).id])  # noqa: E731
        self.a_tractor, self.a_trailer = sensor("tractor_accel"), sensor("trailer_accel")
        self.a_front_axle = sensor("front_axle_accel")
        self.a_tank = int(veh.accel_adr)
        front, rear = self.axle_names[0], self.axle_names[-1]
        self.trailer = int(m.body("trailer").id)
        self.yaw_q = int(m.jnt_qposadr[m.joint("fifth_wheel_yaw").id])
        self.steer_q = np.asarray(veh.index.steer_q)  # the road-wheel angle: mean of the steered wheels
        self.trailer_hubs = np.asarray(veh.hub_site)[np.isin(self.wheel_axle, self.trailer_axles)]
        # the wheels the speed hold drives: the vehicle file's driven axles
        self.drive_sides = np.array([float(veh.p.axles[k].driven) for k in self.wheel_axle])
        driven = [k for k, a in enumerate(veh.p.axles) if a.driven] or list(range(len(veh.p.axles)))
        self.r0 = float(np.mean(veh.r0[driven]))  # the driven wheels' unloaded radius (speed hold)
        # the record's picks in the order PICK_* name them: the tractor, trailer and liquid bodies; the
        # tractor cg, trailer cg and front axle site orientations; the front and rear axle centres; the
        # wheel bodies (`{axle}_wheel_{side}`, wheel order)
        i64 = lambda v: np.array(v, dtype=np.int64)  # noqa: E731
        site = {"tractor_cg": "tractor_cg", "trailer_cg": "trailer_cg", "front_axle": f"{front}_center",
                "rear_axle": f"{rear}_center"}
        base = dict(bodies=i64([m.body(n).id for n in PICK_BODIES]), sites_mat=i64([m.site(site[n]).id for n in PICK_MAT]),
                    sites_pos=i64([m.site(site[n]).id for n in PICK_POS]), trailer=self.trailer)
        self.picks = Picks(wheel_bodies=i64([]), **base)
        self.picks_with_wheels = Picks(wheel_bodies=i64(veh.wheel_body), **base)
