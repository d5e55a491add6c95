"""The controllers' signals: per slot a row of :data:`N_SIG` numbers the controllers write as they run and
every record takes (``Records.ctl``; :mod:`tankmj.sim.derive` names them): the columns ``SIG_*``."""

SIG_STEER = 0  # the road-wheel angle command the step applied (rad)
SIG_STATION = 1  # the driver's reference point (the tractor's front axle centre): its station on the road (m)
SIG_LATERAL = 2  # its lateral offset from the road's reference line (m, + left)
SIG_PATH_ERROR = 3  # its offset from the driver's path (m, + left)
SIG_PREVIEW = 4  # the driver's look-ahead distance (m)
SIG_TARGET_SPEED = 5  # the speed controller's target (m/s)
SIG_ABS = 6  # how many ABS modulators are regulating (not passing the demanded pressure)
SIG_RSC = 7  # the RSC's brake pressure (chamber pressure above push-out, Pa; 0: not braking)
SIG_RSC_AY = 8  # the RSC's filtered lateral acceleration of the trailer (g, + left)
N_SIG = 9
