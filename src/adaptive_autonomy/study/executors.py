"""Where trials run: local worker processes (the default) or a Ray cluster (extra
``[ray]``). Both take the same work, a function and a list of jobs, and give each job's
result with its index as the jobs finish; jobs travel in chunks (a few trials per task,
so that a task is worth shipping). A trial is a pure function of its job, so the results
are the same whatever runs them.

What crosses the network with Ray: the function and the jobs out (a trial's job is its
spec and the study's configuration, a few kilobytes), the results back (a trial's row and
its per-sample table); no bags unless the study records them; and once, the modules of
one's own that ``modules`` names (the operator kinds of ``--import``), through Ray's
runtime environment (``py_modules``), so that every worker imports the same code.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import sys
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any

from ..errors import AdaptiveAutonomyError, ClusterError, ConfigError

#: A task's default number of jobs (trials).
DEFAULT_CHUNK = 4
#: How many times Ray runs a task again after its worker died.
RAY_RETRIES = 3


def _run_chunk(fn: Callable[[Any], Any], chunk: Sequence[tuple[int, Any]]) -> list[tuple[int, Any]]:
    return [(i, fn(job)) for i, job in chunk]


def _chunks(jobs: Sequence[Any], size: int) -> list[list[tuple[int, Any]]]:
    indexed = list(enumerate(jobs))
    return [indexed[k : k + size] for k in range(0, len(indexed), size)]


class _Pooled:
    """A picklable ``chunk -> results`` for a process pool (``fn`` a module-level
    function)."""

    def __init__(self, fn: Callable[[Any], Any]):
        self.fn = fn

    def __call__(self, chunk: list[tuple[int, Any]]) -> list[tuple[int, Any]]:
        return _run_chunk(self.fn, chunk)


@dataclass(frozen=True)
class LocalExecutor:
    """Worker processes on this machine (``jobs`` 1: in this process)."""

    jobs: int = 1
    chunk: int = DEFAULT_CHUNK

    def imap(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """``(index, fn(job))`` for every job, as they finish."""
        chunks = _chunks(jobs, self.chunk)
        if self.jobs <= 1 or len(chunks) <= 1:
            for c in chunks:
                yield from _run_chunk(fn, c)
            return
        ctx = mp.get_context("fork" if sys.platform.startswith("linux") else "spawn")
        with ctx.Pool(min(self.jobs, len(chunks))) as pool:
            for done in pool.imap_unordered(_Pooled(fn), chunks):
                yield from done

    def describe(self) -> str:
        return f"{self.jobs} local worker process{'es' if self.jobs != 1 else ''}"

    def close(self) -> None:
        """Nothing to release."""


class ClusterUnavailable(AdaptiveAutonomyError):
    """The Ray cluster named cannot be reached."""


def _task_error(exc: BaseException) -> AdaptiveAutonomyError:
    """A Ray task's failure as one of this package's errors, in one line: the trial's own
    error as it was raised on the worker (a :class:`~adaptive_autonomy.errors.TrialError`
    names the trial), anything else as a :class:`~adaptive_autonomy.errors.ClusterError`."""
    cause = getattr(exc, "cause", None)
    while cause is not None and getattr(cause, "cause", None) is not None:
        cause = cause.cause  # (a task whose input failed wraps that failure)
    if isinstance(cause, AdaptiveAutonomyError):
        return cause
    what = cause if cause is not None else exc
    lines = [ln.strip() for ln in str(what).splitlines() if ln.strip()]
    text = lines[0] if lines else type(what).__name__
    hint = ""
    if "No module named" in text:
        hint = (
            "; a module of one's own must be importable on every worker: pass it with "
            "--import (a .py file, or a module in the current folder), which ships it"
        )
    return ClusterError(f"a task failed on the Ray cluster: {text}{hint}")


class RayExecutor:
    """Tasks on a Ray cluster: ``address`` "auto" (the cluster this machine belongs to,
    started with ``ray start``), "local" (a cluster of this machine alone, its node address
    127.0.0.1, with ``cpus`` workers, stopped at :meth:`close`; Ray's servers still listen
    on every interface) or a head's ``host:port``. A task
    whose worker dies is run again (up to :data:`RAY_RETRIES` times), so a lost machine
    costs time, not trials. ``modules``: files (``.py``) or package folders every worker
    must import (operator kinds of one's own), shipped with Ray's runtime environment.

    Raises:
        ModuleNotFoundError: without ray (extra ``[ray]``).
        ClusterUnavailable: if the cluster cannot be reached.
    """

    def __init__(
        self,
        address: str = "auto",
        chunk: int = DEFAULT_CHUNK,
        cpus: int | None = None,
        modules: Sequence[str] = (),
    ):
        try:
            import ray
        except ModuleNotFoundError:
            raise ModuleNotFoundError(
                "--ray needs ray: pip install 'adaptive-autonomy[ray]'", name="ray"
            ) from None
        self.address, self.chunk = address, chunk
        self._ray = ray
        self._started = False
        os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")  # nothing leaves the machine
        runtime_env = {"py_modules": list(modules)} if modules else None
        task_env = runtime_env if ray.is_initialized() else None  # (set by someone else)
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"include_dashboard": False, "log_to_driver": False}
            if runtime_env is not None:
                kwargs["runtime_env"] = runtime_env
            if address == "local":
                kwargs.update(num_cpus=cpus or os.cpu_count() or 1, _node_ip_address="127.0.0.1")
            else:
                kwargs["address"] = address
            try:
                ray.init(**kwargs)
            except (ConnectionError, RuntimeError, ValueError) as e:
                raise ClusterUnavailable(
                    f"cannot reach the Ray cluster at {address!r} ({e}); start one with "
                    "`ray start --head`, or use --ray local for this machine alone"
                ) from None
            self._started = True
        self._task = ray.remote(max_retries=RAY_RETRIES, retry_exceptions=False)(_run_chunk)
        if task_env is not None:
            self._task = self._task.options(runtime_env=task_env)

    def imap(self, fn: Callable[[Any], Any], jobs: Sequence[Any]) -> Iterator[tuple[int, Any]]:
        """``(index, fn(job))`` for every job, as the tasks finish."""
        ray = self._ray
        fn_ref = ray.put(fn)
        pending = [self._task.remote(fn_ref, c) for c in _chunks(jobs, self.chunk)]
        while pending:
            ready, pending = ray.wait(pending, num_returns=1)
            for ref in ready:
                try:
                    results = ray.get(ref)
                except ray.exceptions.RayError as exc:
                    for other in pending:
                        ray.cancel(other)
                    raise _task_error(exc) from None
                yield from results

    def describe(self) -> str:
        cpus = int(self._ray.cluster_resources().get("CPU", 0))
        return f"Ray at {self.address} ({cpus} CPUs)"

    def close(self) -> None:
        """Stop the cluster if this executor started it."""
        if self._started:
            self._ray.shutdown()
            self._started = False


Executor = LocalExecutor | RayExecutor


def make_executor(
    jobs: int = 1, ray: str | None = None, chunk: int = DEFAULT_CHUNK, modules: Sequence[str] = ()
) -> Executor:
    """Local worker processes, or Ray at ``ray`` ("auto", "local" or ``host:port``), its
    workers given ``modules`` (local processes import what this one has imported)."""
    if chunk < 1:
        raise ConfigError(f"chunk must be >= 1, got {chunk!r}")
    if ray is None:
        return LocalExecutor(jobs, chunk)
    return RayExecutor(ray, chunk, cpus=jobs if ray == "local" else None, modules=modules)


def ordered(
    executor: Executor,
    fn: Callable[[Any], Any],
    jobs: Sequence[Any],
    progress: Callable[[int, int], None] | None = None,
) -> list[Any]:
    """Every job's result, in the order of ``jobs``."""
    out: list[Any] = [None] * len(jobs)
    if progress is not None:
        progress(0, len(jobs))  # the clock of the rate and the ETA starts now
    for n, (i, result) in enumerate(executor.imap(fn, jobs), start=1):
        out[i] = result
        if progress is not None:
            progress(n, len(jobs))
    return out
