"""Builds the compiled kernel (C++, Eigen, pybind11); the rest is in pyproject.toml."""

import os
import sys
from pathlib import Path

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import setup


def eigen_include() -> str:
    """Eigen's header folder: EIGEN_INCLUDE_DIR, PyPI's cmeel-eigen (a build requirement), or
    Debian's libeigen3-dev."""
    candidates = [os.environ.get("EIGEN_INCLUDE_DIR", "")]
    candidates += [str(Path(p) / "cmeel.prefix" / "include" / "eigen3") for p in sys.path]
    candidates += ["/usr/include/eigen3", "/usr/local/include/eigen3"]
    for folder in candidates:
        if folder and (Path(folder) / "Eigen" / "Core").is_file():
            return folder
    raise SystemExit(
        "ocra_drake: the compiled kernel needs Eigen's headers and none were found: install "
        "the build requirement cmeel-eigen (pip does it from pyproject.toml), or Debian's "
        "libeigen3-dev, or set EIGEN_INCLUDE_DIR to the folder holding Eigen/Core"
    )


setup(
    ext_modules=[
        Pybind11Extension(
            "ocra_drake.controllers._kernel",
            ["ocra_drake/controllers/_kernel.cpp"],
            include_dirs=[eigen_include()],
            cxx_std=17,
            extra_compile_args=["-O3", "-DNDEBUG", "-DEIGEN_MPL2_ONLY"],
        )
    ],
    cmdclass={"build_ext": build_ext},
)
