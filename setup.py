"""Build hook: compile robustid's numba kernels into the built package (see
``robustid/_warmup.py`` and ``robustid/_first_use.py``). Everything else about the package
is in ``pyproject.toml``."""

import os
import subprocess
import sys

from setuptools import setup
from setuptools.command.build_py import build_py


class BuildPyWithKernels(build_py):
    """``build_py``, then the kernels compiled into ``build_lib`` (not for editable
    installs, which cache next to the working tree's sources on first use)."""

    def run(self):
        super().run()
        if getattr(self, "editable_mode", False) or os.environ.get("ROBUSTID_NO_PRECOMPILE"):
            return
        build_lib = os.path.abspath(self.build_lib)
        env = {k: v for k, v in os.environ.items() if k != "NUMBA_CACHE_DIR"}
        # before the build environment's own path (pip's isolated build puts the build
        # requirements there: replacing it would hide numpy and numba)
        env["PYTHONPATH"] = os.pathsep.join(p for p in (build_lib, env.get("PYTHONPATH")) if p)
        print("robustid: compiling the numba kernels into the build (once, about 30 s)")
        try:
            subprocess.run(
                [sys.executable, "-c",
                 "from robustid._warmup import compile_kernels; compile_kernels()"],
                check=True, cwd=build_lib, env=env, timeout=1800,
            )
        except (OSError, subprocess.SubprocessError) as exc:  # never fail the install
            print(f"robustid: kernels not compiled at build time ({exc}); "
                  "they compile on first use")


setup(cmdclass={"build_py": BuildPyWithKernels})
