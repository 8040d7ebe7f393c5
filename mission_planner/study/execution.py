"""Where the parallel commands run their tasks: this process, a pool of local processes,
or a Dask cluster (an existing scheduler, or a LocalCluster started for one command).

A job is `work(context, *task)` for every task, with `context = setup(*setup_args)` built
once per worker process from data sent to it (never from a file only the client has).
Every backend returns the results in the tasks' order, so a result never depends on where
or in which order it was computed. Workers only compute: they write no files, so a task
Dask re-runs after losing a worker does the same thing twice and nothing more.
"""

from __future__ import annotations

import itertools
import logging
import sys
import threading
import traceback
import uuid
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from contextlib import contextmanager
from dataclasses import dataclass
from typing import Any, Protocol, TypeVar

from mission_planner.errors import ExecutionError, InputError

log = logging.getLogger(__name__)

R = TypeVar("R")
DASK_EXTRA = 'pip install "uavplan[distributed]"'
CONNECT_TIMEOUT_S = 10
WORKERS_TIMEOUT_S = 30  # how long a scheduler may take to get its first worker
CONTEXTS_KEPT = 2  # jobs whose context a Dask worker keeps (a batch runs two in turn)


@dataclass(frozen=True, kw_only=True)
class TaskFailure:
    """A task that raised (or whose worker was lost more often than Dask retries)."""

    index: int
    task: str  # what it was, for people: "cmaes seed 3 on paper"
    error: str  # "ValueError: message (file.py:123)"
    traceback: str = ""

    def __str__(self) -> str:
        return f"{self.task}: {self.error}"


class TasksFailed(ExecutionError):
    """Some tasks raised; every other one finished and is in `results` (None where failed).

    An ExecutionError so the command reports it as one message per failed task, not a
    traceback, and fails as any other failed run does.
    """

    def __init__(self, failures: Sequence[TaskFailure], results: Sequence[Any], total: int):
        self.failures = tuple(failures)
        self.results = list(results)
        lines = "; ".join(str(f) for f in self.failures)
        super().__init__(f"{len(self.failures)} of {total} tasks failed: {lines}")


class _Raised:
    """A worker's record of an exception (picklable, unlike some exceptions)."""

    def __init__(self, exc: BaseException) -> None:
        last = traceback.extract_tb(exc.__traceback__)[-1] if exc.__traceback__ else None
        where = f" ({last.filename.rsplit('/', 1)[-1]}:{last.lineno})" if last else ""
        self.error = f"{type(exc).__name__}: {exc}{where}"
        self.traceback = "".join(traceback.format_exception(exc))


def _attempt(work: Callable[..., Any], context: Any, task: tuple[Any, ...]) -> Any:
    try:
        return work(context, *task)
    except Exception as exc:  # one task's failure must not lose the others
        return _Raised(exc)


class Executor(Protocol):
    """Runs a job's tasks; `workers` and `where` say how, for the outputs and people."""

    @property
    def workers(self) -> int: ...

    @property
    def where(self) -> str: ...

    def map(
        self,
        work: Callable[..., R],
        tasks: Sequence[tuple[Any, ...]],
        *,
        setup: Callable[..., Any],
        setup_args: tuple[Any, ...] = (),
        progress: Callable[[R], None] | None = None,
        describe: Callable[[tuple[Any, ...]], str] = repr,
    ) -> list[R]:
        """`work(setup(*setup_args), *task)` for every task, in the tasks' order;
        `progress` called as each finishes. Raises TasksFailed, once every task is done,
        when some raised."""
        ...


class _Collector:
    """Results by task index, the failures, and the progress calls, for every backend."""

    def __init__(
        self,
        tasks: Sequence[tuple[Any, ...]],
        progress: Callable[[Any], None] | None,
        describe: Callable[[tuple[Any, ...]], str],
    ) -> None:
        self.tasks = tasks
        self.progress = progress
        self.describe = describe
        self.results: list[Any] = [None] * len(tasks)
        self.failures: list[TaskFailure] = []

    def done(self, index: int, outcome: Any) -> None:
        if isinstance(outcome, _Raised):
            self.fail(index, outcome.error, outcome.traceback)
            return
        self.results[index] = outcome
        if self.progress is not None:
            self.progress(outcome)

    def fail(self, index: int, error: str, trace: str = "") -> None:
        failure = TaskFailure(
            index=index, task=self.describe(self.tasks[index]), error=error, traceback=trace
        )
        log.warning("task failed: %s", failure)
        if trace:
            log.info("%s", trace)
        self.failures.append(failure)

    def finish(self) -> list[Any]:
        if self.failures:
            self.failures.sort(key=lambda f: f.index)
            raise TasksFailed(self.failures, self.results, len(self.tasks))
        return self.results


# -- local processes ---------------------------------------------------------------------

_LOCAL: dict[str, Any] = {}


def _local_setup(setup: Callable[..., Any], setup_args: tuple[Any, ...]) -> None:
    try:
        _LOCAL["context"] = setup(*setup_args)
    except Exception as exc:  # reported by every task, rather than a broken pool
        _LOCAL["context"] = _Raised(exc)


def _local_call(work: Callable[..., Any], task: tuple[Any, ...]) -> Any:
    context = _LOCAL["context"]
    return context if isinstance(context, _Raised) else _attempt(work, context, task)


@dataclass(frozen=True)
class LocalProcesses:
    """`workers` processes of this machine (this process alone when 1), as `--workers`."""

    workers: int = 1

    @property
    def where(self) -> str:
        return f"{self.workers} local process{'es' if self.workers > 1 else ''}"

    def map(
        self,
        work: Callable[..., R],
        tasks: Sequence[tuple[Any, ...]],
        *,
        setup: Callable[..., Any],
        setup_args: tuple[Any, ...] = (),
        progress: Callable[[R], None] | None = None,
        describe: Callable[[tuple[Any, ...]], str] = repr,
    ) -> list[R]:
        collect = _Collector(tasks, progress, describe)
        if self.workers <= 1 or len(tasks) <= 1:
            _local_setup(setup, setup_args)
            try:
                for i, task in enumerate(tasks):
                    collect.done(i, _local_call(work, task))
            finally:
                _LOCAL.clear()
            return collect.finish()
        with ProcessPoolExecutor(
            max_workers=min(self.workers, len(tasks)),
            initializer=_local_setup,
            initargs=(setup, setup_args),
        ) as pool:
            futures = {pool.submit(_local_call, work, task): i for i, task in enumerate(tasks)}
            for future in as_completed(futures):
                try:
                    outcome = future.result()
                except Exception as exc:  # the process died (BrokenProcessPool)
                    outcome = _Raised(exc)
                collect.done(futures[future], outcome)
        return collect.finish()


def map_in_processes(
    work: Callable[..., R],
    tasks: Sequence[tuple[Any, ...]],
    *,
    workers: int,
    setup: Callable[..., Any],
    setup_args: tuple[Any, ...] = (),
    progress: Callable[[R], None] | None = None,
    describe: Callable[[tuple[Any, ...]], str] = repr,
) -> list[R]:
    """`LocalProcesses(workers).map(...)`: the pool `compare` and Monte-Carlo had."""
    return LocalProcesses(workers).map(
        work, tasks, setup=setup, setup_args=setup_args, progress=progress, describe=describe
    )


# -- Dask --------------------------------------------------------------------------------

# One of our tasks at a time in a worker process: the tasks touch process-global state
# (CMA-ES seeds numpy's global generator, JSBSim), so a worker with several threads must
# not interleave two of them, or a result would depend on where it ran.
_RUN_LOCK = threading.Lock()
_CONTEXTS: dict[str, Any] = {}


def _dask_call(
    work: Callable[..., Any],
    setup: Callable[..., Any],
    key: str,
    setup_args: tuple[Any, ...],
    task: tuple[Any, ...],
) -> Any:
    with _RUN_LOCK:
        context = _CONTEXTS.get(key)
        if context is None:
            try:
                context = setup(*setup_args)
            except Exception as exc:
                context = _Raised(exc)
            _CONTEXTS[key] = context
            for old in list(_CONTEXTS)[:-CONTEXTS_KEPT]:
                del _CONTEXTS[old]
        if isinstance(context, _Raised):
            return context
        return _attempt(work, context, task)


class DaskCluster:
    """The workers of a Dask scheduler, through a `distributed.Client`."""

    def __init__(self, client: Any, *, started_here: bool) -> None:
        self.client = client
        info = client.scheduler_info()
        workers = info.get("workers", {})
        self.workers = len(workers)
        self.threads = sum(int(w.get("nthreads", 1)) for w in workers.values())
        kind = "a LocalCluster" if started_here else "Dask"
        self.where = f"{kind} at {info.get('address', '?')} ({self.workers} worker(s))"
        self.dashboard: str | None = (
            client.dashboard_link if "dashboard" in info.get("services", {}) else None
        )
        self._jobs = itertools.count()

    def map(
        self,
        work: Callable[..., R],
        tasks: Sequence[tuple[Any, ...]],
        *,
        setup: Callable[..., Any],
        setup_args: tuple[Any, ...] = (),
        progress: Callable[[R], None] | None = None,
        describe: Callable[[tuple[Any, ...]], str] = repr,
    ) -> list[R]:
        from distributed import as_completed as dask_as_completed

        collect = _Collector(tasks, progress, describe)
        if not tasks:
            return collect.finish()
        job = f"uavplan-{uuid.uuid4().hex[:12]}-{next(self._jobs)}"
        # The setup data (the scenario, terrain grid included) goes to every worker once;
        # each task names it and carries its own seed or flight.
        [shared] = self.client.scatter([setup_args], broadcast=True, hash=False)
        futures = {
            self.client.submit(
                _dask_call, work, setup, job, shared, task, key=f"{job}-{i}", pure=False
            ): i
            for i, task in enumerate(tasks)
        }
        try:
            for future in dask_as_completed(futures, loop=self.client.loop):
                i = futures[future]
                try:
                    outcome = future.result()
                except Exception as exc:  # KilledWorker: lost more often than retried
                    outcome = _Raised(exc)
                collect.done(i, outcome)
        finally:
            self.client.cancel([*futures, shared])
        return collect.finish()


def _import_distributed(flag: str) -> Any:
    try:
        import distributed
    except ImportError:
        raise InputError(
            f"needs Dask, which is not installed: {DASK_EXTRA}", path="command line", field=flag
        ) from None
    return distributed


@contextmanager
def _dask(spec: ExecutionSpec, announce: Callable[[str], None]) -> Iterator[DaskCluster]:
    flag = "--scheduler" if spec.scheduler is not None else "--dask-local"
    distributed = _import_distributed(flag)
    if logging.getLogger().getEffectiveLevel() >= logging.WARNING:
        # Dask logs its every step at INFO, and its shutdown races as errors: only -v
        # shows them.
        logging.getLogger("distributed").setLevel(logging.CRITICAL)
    cluster = None
    if spec.scheduler is not None:
        try:
            client = distributed.Client(
                spec.scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False
            )
        except (OSError, TimeoutError, ValueError) as exc:
            raise InputError(
                f"cannot reach the Dask scheduler {spec.scheduler}: {exc}",
                path="command line",
                field=flag,
            ) from None
    else:
        cluster = distributed.LocalCluster(
            n_workers=spec.dask_local,
            threads_per_worker=1,
            processes=True,
            dashboard_address=":0",  # any free port: others may be running one
            silence_logs=logging.CRITICAL,  # a task's failure comes back as its result
        )
        client = distributed.Client(cluster, set_as_default=False)
    try:
        try:
            client.wait_for_workers(1, timeout=WORKERS_TIMEOUT_S)
        except TimeoutError:
            raise InputError(
                f"the Dask scheduler {spec.scheduler} has no worker after "
                f"{WORKERS_TIMEOUT_S} s (start some with dask-worker {spec.scheduler})",
                path="command line",
                field=flag,
            ) from None
        executor = DaskCluster(client, started_here=cluster is not None)
        dashboard = executor.dashboard or "none (install bokeh for one)"
        announce(f"running on {executor.where}; dashboard: {dashboard}")
        if executor.threads > executor.workers:
            announce(
                "note: workers with several threads run one uavplan task at a time each; "
                "start them with --nthreads 1 --nworkers N to use every core"
            )
        yield executor
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


# -- choosing one ------------------------------------------------------------------------


@dataclass(frozen=True, kw_only=True)
class ExecutionSpec:
    """What `--workers`, `--scheduler` and `--dask-local` asked for (at most one)."""

    workers: int = 1
    scheduler: str | None = None
    dask_local: int | None = None

    @property
    def dask(self) -> bool:
        return self.scheduler is not None or self.dask_local is not None


def _stderr(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def _silent(line: str) -> None:
    pass


@contextmanager
def open_executor(spec: ExecutionSpec, *, quiet: bool = False) -> Iterator[Executor]:
    """The executor `spec` names, for the duration of a command; a LocalCluster it
    started is stopped on leaving. On Dask, the address and the dashboard link are printed
    once, on stderr (unless `quiet`)."""
    if not spec.dask:
        yield LocalProcesses(spec.workers)
        return
    with _dask(spec, _silent if quiet else _stderr) as executor:
        yield executor


def add_execution_options(
    parser: Any, *, what: str, workers_flag: bool = True, workers_metavar: str = "N"
) -> None:
    """--workers (unless the command has its own), --scheduler and --dask-local."""
    if workers_flag:
        parser.add_argument(
            "--workers",
            type=int,
            metavar=workers_metavar,
            help=f"parallel local processes for the {what} (default: the CPUs available, "
            "at most 8); the results do not depend on it",
        )
    parser.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help=f"run the {what} on the Dask scheduler at ADDRESS (tcp://host:8786) instead; "
        f"needs {DASK_EXTRA} (docs/distributed.md)",
    )
    parser.add_argument(
        "--dask-local",
        type=int,
        metavar="N",
        help=f"run the {what} on a Dask LocalCluster of N workers started for this command",
    )


def execution_from(args: Any, *, default_workers: int) -> ExecutionSpec:
    """The options checked (exit 2, before anything runs); Dask's presence included."""
    workers = getattr(args, "workers", None)
    scheduler = getattr(args, "scheduler", None)
    dask_local = getattr(args, "dask_local", None)
    given = [
        flag
        for flag, value in (
            ("--workers", workers),
            ("--scheduler", scheduler),
            ("--dask-local", dask_local),
        )
        if value is not None
    ]
    if len(given) > 1:
        raise InputError(
            f"give one of --workers, --scheduler and --dask-local, not {' and '.join(given)}",
            path="command line",
            field=given[1],
        )
    for flag, value in (("--workers", workers), ("--dask-local", dask_local)):
        if value is not None and value < 1:
            raise InputError(
                f"expected an integer >= 1, got {value}", path="command line", field=flag
            )
    if scheduler is not None and not scheduler.strip():
        raise InputError(
            "expected a scheduler address such as tcp://host:8786",
            path="command line",
            field="--scheduler",
        )
    if scheduler is not None or dask_local is not None:
        _import_distributed("--scheduler" if scheduler is not None else "--dask-local")
    return ExecutionSpec(
        workers=workers or default_workers, scheduler=scheduler, dask_local=dask_local
    )
