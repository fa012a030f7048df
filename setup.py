"""Builds the compiled kernel (C++, Eigen, pybind11) and maps the top-level models/ and tasksets/
into the package as its data; the rest is in pyproject.toml."""

import os
import sys
from pathlib import Path

from pybind11.setup_helpers import Pybind11Extension, build_ext
from setuptools import find_packages, setup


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


#: The top-level data folders, installed as packages of ocra_drake (read with importlib.resources:
#: ocra_drake/data/__init__.py), with the files each carries.
MODEL_FILES = ["*/*.urdf", "*/package.xml", "*/README.md", "*/LICENSE", "*/meshes/*"]
DATA_PACKAGES = {
    "ocra_drake.data.models": ("models", MODEL_FILES),
    "ocra_drake.data.tasksets": ("tasksets", ["*.xml"]),
}


setup(
    packages=find_packages(include=["ocra_drake", "ocra_drake.*"]) + list(DATA_PACKAGES),
    package_dir={name: folder for name, (folder, _) in DATA_PACKAGES.items()},
    package_data={name: files for name, (_, files) in DATA_PACKAGES.items()},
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
