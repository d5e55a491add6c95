"""The wheel's build also compiles tankmj's kernels, so that the first run after an install loads them.

Everything else is in pyproject.toml. After the packages are copied into the build folder, the build runs
``python -m tankmj.precompile`` on that copy (tankmj's first uses, shortened: ~1-2 minutes on 2 cores)
and ships numba's cache in the wheel as ``tankmj/_kernels`` (tankmj/precompile.py says how it is used).
It needs tankmj's dependencies in the build environment: the build backend (_build/tankmj_backend.py)
asks for them. Not for an editable install (its sources change; it compiles at first use, as numba does),
nor with ``TANKMJ_PRECOMPILE=0``. A compile that fails leaves a wheel without kernels, never a failed
install.
"""

import os
import shutil
import subprocess
import sys
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from tankmj_backend import precompile_wanted  # the build backend's module (pyproject.toml: backend-path)

ROOT = Path(__file__).resolve().parent


class BuildPyAndKernels(build_py):
    def run(self):
        super().run()
        if getattr(self, "editable_mode", False) or not precompile_wanted():
            return
        lib = Path(self.build_lib).resolve()
        into = lib / "tankmj" / "_kernels"
        env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "TANKMJ_CACHE_DIR")}
        # the build environment's own path (pip's isolated environment: tankmj's dependencies) kept behind it
        env["PYTHONPATH"] = os.pathsep.join([str(lib)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
        print("tankmj: compiling the kernels of its first uses into the wheel (1-2 minutes; TANKMJ_PRECOMPILE=0: "
              "at first use instead)", file=sys.stderr, flush=True)
        try:
            subprocess.run([sys.executable, "-m", "tankmj.precompile", "--scenarios", str(ROOT / "scenarios"),
                            "--into", str(into)], env=env, cwd=str(lib), check=True)
        except (OSError, subprocess.CalledProcessError) as e:
            print(f"tankmj: the kernels were not compiled ({e}); they compile at first use", file=sys.stderr)
            shutil.rmtree(into, ignore_errors=True)


setup(cmdclass={"build_py": BuildPyAndKernels})
