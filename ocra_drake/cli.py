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


def single_threaded_blas() -> None:
    """Limits NumPy's BLAS and LAPACK to one thread for the rest of the process.

    A control tick multiplies and factors small matrices (a few hundred
    rows): threads only add synchronization, and on a loaded machine a
    threaded SVD of iCub's hierarchy rows took 64 ms against 4.5 ms on one
    thread. The command lines call this first; a program that embeds the
    controllers should do the same (or set ``OPENBLAS_NUM_THREADS=1``).
    """
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
