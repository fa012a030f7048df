"""The data ocra_drake ships: its robot models and task sets, read as package data.

In the repository they are the top-level folders ``models/`` and ``tasksets/``;
the packaging maps them in as ``ocra_drake.data.models`` and
``ocra_drake.data.tasksets`` (``setup.py``), so that a wheel carries them and an
editable install reads the repository's own. See docs/packaging.md.
"""

from __future__ import annotations

import importlib.resources
from pathlib import Path

from ocra_drake.exceptions import ModelError

__all__ = ["models_dir", "tasksets_dir"]


def _folder(package: str) -> Path:
    """The folder of a data package, as a file-system path (Drake reads files by path)."""
    try:
        folder = importlib.resources.files(package)
    except ModuleNotFoundError:
        raise ModelError(
            f"ocra_drake's package data {package!r} is not installed: an install made before "
            "it was packaged; install ocra_drake again (pip install -e . in the repository)"
        ) from None
    if not isinstance(folder, Path):
        raise ModelError(
            f"ocra_drake's package data {package!r} is not on the file system ({folder!r}): "
            "install ocra_drake unzipped (pip does)"
        )
    return folder


def models_dir() -> Path:
    """The robot models: ``icub/``, ``arm/`` (the repository's ``models/``)."""
    return _folder("ocra_drake.data.models")


def tasksets_dir() -> Path:
    """The shipped task sets (the repository's ``tasksets/``)."""
    return _folder("ocra_drake.data.tasksets")
