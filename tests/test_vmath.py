"""The vectorisable elementary functions (tankmj.vehicle.vmath) against numpy's (libm's), in ulps, over the
arguments the Magic Formula and the slip relaxation make and far beyond; and that a loop calling them
compiles to SIMD code (the reason they exist)."""

from __future__ import annotations

import numpy as np
import pytest
from numba import njit

from tankmj.vehicle import vmath


def _loop(f):
    @njit(error_model="numpy", fastmath={"contract"})  # as the force kernel compiles them (FMA allowed)
    def run(x, out):
        for i in range(x.shape[0]):
            out[i] = f(x[i])

    return run


FUNCS = {"atan": (vmath.atan, np.arctan), "sin": (vmath.sin, np.sin), "cos": (vmath.cos, np.cos),
         "tan": (vmath.tan, np.tan), "exp": (vmath.exp, np.exp), "expm1": (vmath.expm1, np.expm1)}
ULPS = {"atan": 2, "sin": 2, "cos": 2, "tan": 3, "exp": 2, "expm1": 2}


def _args(name):
    rng = np.random.default_rng(11)
    if name == "atan":
        x = np.concatenate([rng.normal(0, 1, 20000), rng.normal(0, 30, 20000), np.linspace(-3, 3, 20001),
                            [0.66, -0.66, 2.414213562373095, 1e-300, 1e300, -1e300]])
    elif name in ("sin", "cos", "tan"):
        x = np.concatenate([rng.uniform(-4, 4, 40000), rng.uniform(-1e4, 1e4, 20000), np.linspace(-7, 7, 20001)])
    elif name == "exp":
        x = np.concatenate([rng.uniform(-700, 700, 20000), rng.normal(0, 1, 20000), np.linspace(-5, 5, 20001)])
    else:
        x = np.concatenate([rng.normal(0, 1, 20000), -rng.exponential(0.1, 20000), np.linspace(-1, 1, 20001),
                            np.geomspace(1e-12, 0.4, 2000), -np.geomspace(1e-12, 50, 2000)])
    return x


@pytest.mark.parametrize("name", list(FUNCS))
def test_within_a_few_ulp_of_libm(name):
    f, ref = FUNCS[name]
    x = _args(name)
    out = np.empty_like(x)
    _loop(f)(x, out)
    want = ref(x)
    ulp = np.spacing(np.abs(want))
    err = np.abs(out - want) / ulp
    if name == "cos" or name == "tan":  # near a zero of cos the reference's own spacing is the tiny one
        err = np.where(np.abs(want) < 1e-8, np.abs(out - want) / np.spacing(1.0), err)
    assert err.max() <= ULPS[name], (name, float(err.max()), float(x[np.argmax(err)]))


def test_limits():
    x = np.array([0.0, -0.0, np.inf, -np.inf, -800.0, 800.0, 709.0, -708.0, 709.78, 709.7827])
    out = np.empty_like(x)
    _loop(vmath.exp)(x, out)
    assert out[0] == 1.0 and out[1] == 1.0 and out[2] == np.inf and out[3] == 0.0 and out[4] == 0.0
    assert out[5] == np.inf
    np.testing.assert_allclose(out[6:], np.exp(x[6:]), rtol=4e-16)
    _loop(vmath.atan)(x[:4], out[:4])
    assert out[0] == 0.0 and out[2] == np.pi / 2 and out[3] == -np.pi / 2
    _loop(vmath.expm1)(np.array([-1e3, 1e-300]), out[:2])
    assert out[0] == -1.0 and out[1] == 1e-300


def test_a_loop_of_them_is_vectorised():
    @njit(error_model="numpy")
    def mf(B, C, D, E, x, out):
        for i in range(x.shape[0]):
            bx = B[i] * x[i]
            out[i] = D[i] * vmath.sin(C[i] * vmath.atan(bx - E[i] * (bx - vmath.atan(bx))))

    a = np.linspace(0.1, 1.0, 18)
    out = np.empty(18)
    mf(a, a, a, a, a, out)
    ir = mf.inspect_llvm(mf.signatures[0])
    assert "<4 x double>" in ir or "<2 x double>" in ir
