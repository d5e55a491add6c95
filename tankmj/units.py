"""Physical constants shared by the modules (one definition each)."""

#: standard gravity, m/s^2 (ISO 80000-3; CGPM 1901): the g of every "in g" figure and MuJoCo's gravity
G = 9.80665
