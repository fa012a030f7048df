"""Helpers shared by the command lines (``ocra_drake.sim``, ``ocra_drake.bench``)."""

from __future__ import annotations

from pathlib import Path

from ocra_drake.exceptions import InvalidInputError


def check_output_path(option: str, path: str | Path, *, suffix: str | None = None) -> Path:
    """Refuses an output path before a long run rather than after it.

    Args:
        option: The command-line option, for the message (e.g. "--json").
        path: The file to be written.
        suffix: The required file suffix (e.g. ".png"), or None.

    Returns:
        The path.

    Raises:
        InvalidInputError: naming the option and the path.
    """
    path = Path(path)
    if path.is_dir():
        raise InvalidInputError(f"{option} {path}: is a directory, expected a file name")
    if not path.parent.is_dir():
        raise InvalidInputError(f"{option} {path}: folder {path.parent} does not exist")
    if suffix is not None and path.suffix.lower() != suffix:
        raise InvalidInputError(f"{option} {path}: expected a {suffix} file name")
    return path
