"""One BLAS thread for the process: the controllers' matrices are small."""

from __future__ import annotations

_LIMITED = False


def single_threaded_blas() -> None:
    """Limits NumPy's BLAS and LAPACK to one thread for the rest of the process (once).

    A control tick multiplies and factors small matrices (a few hundred rows):
    threads only add synchronization, and on a loaded machine a threaded SVD of
    iCub's hierarchy rows took 64 ms against 4.5 ms on one thread (GHC's tick
    167 ms against 30 ms). Every controller calls this when it is built, so that
    a Diagram built by a user runs as the command lines do; it is process-wide
    (BLAS has one thread pool), which also keeps the rest of the process's small
    linear algebra off threads.
    """
    global _LIMITED
    if _LIMITED:
        return
    from threadpoolctl import threadpool_limits

    threadpool_limits(limits=1, user_api="blas")
    _LIMITED = True
