"""The task sets shipped with ocra_drake, and how a task-set path finds one outside the repository.

A relative path that does not exist, written ``NAME.xml`` or ``tasksets/NAME.xml``,
is the shipped task set ``NAME.xml`` (package data, :mod:`ocra_drake.data`): so
``python -m ocra_drake.sim tasksets/standing.xml`` runs from any folder.
"""

from __future__ import annotations

import errno
import os
from pathlib import Path

from ocra_drake.data import tasksets_dir

__all__ = ["TASKSETS_DIR", "resolve_taskset_path", "shipped_taskset_names"]

#: The task sets shipped with ocra_drake (``tasksets/`` in the repository).
TASKSETS_DIR: Path = tasksets_dir()


def shipped_taskset_names() -> tuple[str, ...]:
    """The file names of the shipped task sets, sorted."""
    return tuple(sorted(p.name for p in TASKSETS_DIR.glob("*.xml")))


def resolve_taskset_path(path: str | os.PathLike) -> Path:
    """The file a task-set path names: the path itself when it exists, else, for a relative
    ``NAME.xml`` or ``tasksets/NAME.xml``, the shipped task set of that name.

    Raises:
        FileNotFoundError: for a path that is neither, naming the folder it was looked for
            in and the shipped task sets.
    """
    given = Path(os.fspath(path))
    if given.exists():
        return given
    shipped = TASKSETS_DIR / given.name
    names_a_shipped_one = not given.is_absolute() and given.parent in (Path("."), Path("tasksets"))
    if names_a_shipped_one and shipped.is_file():
        return shipped
    where = "" if given.is_absolute() else f" (relative to {Path.cwd()})"
    raise FileNotFoundError(
        errno.ENOENT,
        f"No such file{where}, nor a shipped task set of that name (a relative NAME.xml or "
        f"tasksets/NAME.xml that does not exist is the shipped one: "
        f"{', '.join(shipped_taskset_names())})",
        str(given),
    )
