"""The build backend: setuptools' own, and a wheel's build environment also gets tankmj's dependencies.

A regular install compiles tankmj's kernels while its wheel is built (``setup.py``, :mod:`tankmj.precompile`),
which imports tankmj and so needs what it needs: ``get_requires_for_build_wheel`` adds the project's
``dependencies`` (read from pyproject.toml, the one list) to setuptools' build requirements. An editable
install's build, an sdist's and a wheel's with ``TANKMJ_PRECOMPILE=0`` do not compile and need nothing more.
"""

import os
import tomllib
from pathlib import Path

from setuptools import build_meta as _setuptools
from setuptools.build_meta import *  # noqa: F401,F403  (every hook setuptools defines)


#: the environment variable that turns the compile at build off ("0")
ENV = "TANKMJ_PRECOMPILE"


def precompile_wanted() -> bool:
    """Whether a wheel's build compiles the kernels (``TANKMJ_PRECOMPILE`` not 0/off/no/false)."""
    return os.environ.get(ENV, "1").strip().lower() not in ("0", "off", "no", "false")


def get_requires_for_build_wheel(config_settings=None):
    if not precompile_wanted():
        return _setuptools.get_requires_for_build_wheel(config_settings)
    with open(Path(__file__).resolve().parents[1] / "pyproject.toml", "rb") as f:
        deps = tomllib.load(f)["project"]["dependencies"]
    return list(_setuptools.get_requires_for_build_wheel(config_settings)) + list(deps)
