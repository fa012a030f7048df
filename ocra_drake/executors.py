"""Where the runs of a study execute: in process, in a local process pool, or on Ray.

One interface, :class:`Executor` (:class:`InProcess`, :class:`LocalPool` with the
``spawn`` start method, :class:`RayExecutor`), behind ``python -m
ocra_drake.sweep`` and ``python -m ocra_drake.robustness``; independent seeded
jobs, so the three give the same results, and a job that raises is an
:class:`Outcome` with its error. Why ``spawn``, and the options:
docs/studies.md ("Executors").
"""

from __future__ import annotations

import abc
import dataclasses
import os
import sys
import traceback
from collections.abc import Callable, Iterable, Iterator, Sequence

from ocra_drake.exceptions import InvalidInputError

#: How to install the Ray extra (in messages).
RAY_INSTALL = "pip install 'ocra_drake[ray]'"


@dataclasses.dataclass
class Outcome:
    """What one job gave.

    Attributes:
        value: The function's return value (None when it raised).
        error: ``"TypeName: message"`` when the job raised, else None.
        traceback: The job's traceback when it raised, else None.
        lost: True when the job did not fail by itself but its worker did (a
            process that died, a Ray node lost): running it again may work.
    """

    value: object = None
    error: str | None = None
    traceback: str | None = None
    lost: bool = False

    @property
    def ok(self) -> bool:
        return self.error is None


def call(fn: Callable, job) -> Outcome:
    """Runs ``fn(job)`` and wraps what it returns or raises (in the worker)."""
    try:
        return Outcome(value=fn(job))
    except Exception as e:
        return Outcome(error=f"{type(e).__name__}: {e}", traceback=traceback.format_exc())


def default_workers() -> int:
    """The number of cores this process may run on (its CPU affinity), at least 1."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # not on Linux
        return max(1, os.cpu_count() or 1)


class Executor(abc.ABC):
    """Runs independent jobs and yields their outcomes as they finish.

    Use it as a context manager (``with make_executor() as executor:``); it
    starts its workers when first used and stops them on exit.

    Attributes:
        workers: How many jobs run at once (at most).
    """

    workers: int = 1

    @property
    @abc.abstractmethod
    def description(self) -> str:
        """What it is, for messages ("local pool of 2 worker processes")."""

    @abc.abstractmethod
    def run(self, fn: Callable, jobs: Sequence) -> Iterator[tuple[int, Outcome]]:
        """Runs ``fn(job)`` for every job.

        Args:
            fn: A module-level function (workers import it by name).
            jobs: Its arguments, picklable.

        Yields:
            ``(index in jobs, Outcome)`` as each job finishes, in any order.
            Stopping the iteration early (``break``, an exception) cancels
            the jobs not started yet.
        """

    def close(self) -> None:  # noqa: B027 (optional hook)
        """Stops the workers."""

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class InProcess(Executor):
    """One job after the other in this process."""

    workers = 1

    @property
    def description(self) -> str:
        return "in process (1 worker)"

    def run(self, fn, jobs):
        for i, job in enumerate(jobs):
            yield i, call(fn, job)


def _init_worker() -> None:
    # One worker per core: the numerical libraries must not start threads of
    # their own (the controller limits BLAS too; this covers what it does not).
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")


class LocalPool(Executor):
    """A pool of worker processes on this machine (``spawn`` start method).

    With one worker, or one job, the jobs run in this process instead (a
    pool would only add a process start). As with any ``spawn`` pool, a
    script that uses it keeps its own work under ``if __name__ ==
    "__main__":`` (each worker imports the main module).

    Args:
        workers: Worker processes; None for :func:`default_workers`. The pool
            starts no more workers than there are jobs.
    """

    def __init__(self, workers: int | None = None):
        workers = default_workers() if workers is None else workers
        _check_workers(workers)
        self.workers = workers
        self._pool = None
        self._pool_size = 0

    @property
    def description(self) -> str:
        return f"local pool of {self.workers} worker process{'es' if self.workers > 1 else ''}"

    def _get_pool(self, size: int):
        import multiprocessing
        from concurrent.futures import ProcessPoolExecutor

        if self._pool is None or self._pool_size < size:
            self.close()
            self._pool = ProcessPoolExecutor(
                max_workers=size,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_init_worker,
            )
            self._pool_size = size
        return self._pool

    def run(self, fn, jobs):
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        size = min(self.workers, len(jobs))
        if size <= 1:
            yield from InProcess().run(fn, jobs)
            return
        pool = self._get_pool(size)
        futures = {pool.submit(call, fn, job): i for i, job in enumerate(jobs)}
        broken = False
        try:
            pending = set(futures)
            while pending:
                done, pending = wait(pending, return_when=FIRST_COMPLETED)
                for future in sorted(done, key=futures.get):
                    try:
                        outcome = future.result()
                    except BrokenProcessPool as e:
                        broken = True
                        outcome = Outcome(error=f"worker process died: {e}", lost=True)
                    except Exception as e:  # e.g. a job that does not pickle
                        outcome = Outcome(error=f"{type(e).__name__}: {e}")
                    yield futures[future], outcome
        finally:
            for future in futures:
                future.cancel()
            if broken:
                self.close()

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None
            self._pool_size = 0


class RayExecutor(Executor):
    """Jobs as Ray tasks (one CPU each).

    Args:
        address: None to start a local Ray instance on this machine (or join
            the cluster that ``ray start`` or ``RAY_ADDRESS`` names, as
            ``ray.init()`` does); else the address of an existing cluster
            (``"auto"``, ``"HOST:6379"``, ``"ray://HOST:10001"``). The nodes
            of a remote cluster need ocra_drake installed.
        workers: For a local instance, how many CPUs it may use (None: every
            core); for a cluster, ignored (the cluster schedules).

    Raises:
        InvalidInputError: when Ray is not installed (with the command that
            installs it).
    """

    def __init__(self, address: str | None = None, workers: int | None = None):
        try:
            import ray  # noqa: F401
        except ImportError:
            raise InvalidInputError(
                f"Ray is not installed: {RAY_INSTALL} (or run without --ray: the local "
                "process pool is the default)"
            ) from None
        if workers is not None:
            _check_workers(workers)
        self.address = address or None
        self.workers = workers or default_workers()
        self._started = False

    @property
    def description(self) -> str:
        where = self.address or f"a local Ray instance ({self.workers} CPUs)"
        return f"Ray on {where}"

    def _init(self) -> None:
        import ray

        if ray.is_initialized():
            return
        options = {"include_dashboard": False, "log_to_driver": False, "configure_logging": False}
        if self.address is None and not os.environ.get("RAY_ADDRESS"):
            options["num_cpus"] = self.workers
        ray.init(address=self.address, **options)
        self._started = True
        if self.address is not None or os.environ.get("RAY_ADDRESS"):
            self.workers = max(1, int(ray.cluster_resources().get("CPU", 1)))

    def run(self, fn, jobs):
        import ray

        if not jobs:
            return
        self._init()
        remote = ray.remote(num_cpus=1, max_retries=0)(call)
        refs = {remote.remote(fn, job): i for i, job in enumerate(jobs)}
        try:
            pending = list(refs)
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    try:
                        outcome = ray.get(ref)
                    except ray.exceptions.RayError as e:
                        outcome = Outcome(
                            error=f"Ray task lost: {type(e).__name__}: {e}", lost=True
                        )
                    yield refs[ref], outcome
        finally:
            for ref in refs:
                ray.cancel(ref, force=False)

    def close(self) -> None:
        if self._started:
            import ray

            ray.shutdown()
            self._started = False


def _check_workers(workers) -> None:
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise InvalidInputError(f"workers={workers!r}: expected a whole number >= 1")


def make_executor(workers: int | None = None, ray: str | None = None) -> Executor:
    """The executor a command line asks for.

    Args:
        workers: Jobs at once: 1 runs in process; None for one per core.
        ray: None for this machine only; "" for Ray on a local instance (or
            the cluster ``ray.init()`` finds); an address for that cluster.

    Raises:
        InvalidInputError: for a bad ``workers``, or ``ray`` without Ray installed.
    """
    if ray is not None:
        return RayExecutor(address=ray or None, workers=workers)
    if workers == 1:
        return InProcess()
    return LocalPool(workers)


def add_executor_arguments(parser) -> None:
    """Adds ``--workers N`` and ``--ray [ADDRESS]`` to an :mod:`argparse` parser."""
    parser.add_argument(
        "--workers",
        type=int,
        metavar="N",
        help=f"runs at once on this machine (default: one per core, {default_workers()} here; "
        "1 runs them one after the other in this process)",
    )
    parser.add_argument(
        "--ray",
        nargs="?",
        const="",
        metavar="ADDRESS",
        help="run on Ray: alone, a local Ray instance (or the cluster `ray start` made); with "
        f"an ADDRESS, that cluster (needs {RAY_INSTALL})",
    )


def executor_from_args(args) -> Executor:
    """The executor of the options :func:`add_executor_arguments` added."""
    return make_executor(workers=args.workers, ray=args.ray)


def run_with_progress(
    executor: Executor,
    fn: Callable,
    jobs: Sequence,
    *,
    desc: str = "runs",
    progress: bool = True,
    initial_failed: int = 0,
) -> Iterable[tuple[int, Outcome]]:
    """:meth:`Executor.run` with a progress bar of the whole study on stderr.

    The bar shows the runs done of the total, the failed ones, the rate and
    the time left.
    """
    from tqdm import tqdm

    failed = initial_failed
    with tqdm(
        total=len(jobs),
        desc=desc,
        unit="run",
        disable=not progress,
        file=sys.stderr,
        dynamic_ncols=True,
        smoothing=0.0,
    ) as bar:
        bar.set_postfix(failed=failed)
        for i, outcome in executor.run(fn, jobs):
            failed += not outcome.ok
            bar.set_postfix(failed=failed)
            bar.update(1)
            yield i, outcome


__all__ = [
    "RAY_INSTALL",
    "Executor",
    "InProcess",
    "LocalPool",
    "Outcome",
    "RayExecutor",
    "add_executor_arguments",
    "call",
    "default_workers",
    "executor_from_args",
    "make_executor",
    "run_with_progress",
]
