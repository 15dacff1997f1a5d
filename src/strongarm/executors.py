"""Where the independent tasks of a batch, sweep or grid run: one small interface.

The batch and sweep code builds a list of tasks, each a pure function of its
arguments (inputs, seed, chunk), and hands them to an :class:`Executor`; the
executor only decides *where* they run.  Results come back in task order
(:meth:`Executor.imap`), so every executor gives the same table row for row.

Executors
---------
``serial``
    In this process (one task, or one core).
``local``
    A process pool on this host, one process per core (``fork`` where the OS
    has it): strongarm's behaviour without the ``dask`` extra.
``cluster``
    An embedded ``dask.distributed.LocalCluster``, one single-threaded worker
    process per core, started and closed by the command.
``tcp://HOST:PORT``
    An existing Dask scheduler; its workers must import the same strongarm.

:func:`make_executor` picks one from ``--scheduler`` / ``STRONGARM_SCHEDULER``.
Dask reruns a task whose worker died; since a task is pure, the rerun gives
the same rows and each task's result is taken once, so no sample is lost or
counted twice.
"""

from __future__ import annotations

import os
import pickle
import re
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field

from .errors import ConfigError

__all__ = ["Executor", "SerialExecutor", "PoolExecutor", "DaskExecutor", "make_executor", "dask_available",
           "SCHEDULER_ENV"]

#: Environment variable naming the scheduler when ``--scheduler`` is not given.
SCHEDULER_ENV = "STRONGARM_SCHEDULER"

_ADDRESS = re.compile(r"^(tcp|tls)://[A-Za-z0-9_.\-\[\]:]+:\d{1,5}$")

NO_DASK_NOTE = ("the dask extra is not installed: tasks run on the local process pool "
                "(pip install 'strongarm[dask]' for an embedded cluster or --scheduler)")


def dask_available() -> bool:
    """Whether ``dask.distributed`` can be imported."""
    try:
        import distributed  # noqa: F401
    except ImportError:
        return False
    return True


@dataclass
class Executor:
    """Runs independent tasks; subclasses say where.

    Attributes
    ----------
    name : str
        ``serial``, ``local``, ``cluster`` or the scheduler's address.
    workers : int
        Processes the tasks are spread over (for the window of tasks in flight).
    notes : list of str
        What the choice of executor implies (e.g. the dask extra is missing).
    """

    name: str = "serial"
    workers: int = 1
    notes: list = field(default_factory=list)

    def imap(self, fn: Callable, tasks: Sequence[tuple], done: Callable[[int, int], None] | None = None,
             shared=None, window: int | None = None) -> Iterator:
        """Yield ``fn(shared, *task)`` (or ``fn(*task)`` when ``shared`` is None) for each task, in
        task order.

        ``done(completed, total)`` is called as each task completes (in completion order: it feeds a
        progress bar).  At most ``window`` tasks (default 4 per worker) are in flight or waiting to
        be yielded, so memory does not grow with the number of tasks.
        """
        total = len(tasks)
        for i, t in enumerate(tasks):
            r = fn(*t) if shared is None else fn(shared, *t)
            if done is not None:
                done(i + 1, total)
            yield r

    def close(self) -> None:
        """Release the processes (idempotent)."""

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
        return False


class SerialExecutor(Executor):
    """Every task in this process, one after the other."""

    def __init__(self, notes=()):
        super().__init__("serial", 1, list(notes))


def _ordered(submit, wait_one, tasks, done, window):
    """Common windowed, ordered collection: ``submit(i) -> handle``; ``wait_one(pending) -> (i, result)``."""
    total = len(tasks)
    pending, ready = {}, {}
    nxt_submit = nxt_yield = completed = 0
    while nxt_yield < total:
        while nxt_submit < total and len(pending) + len(ready) < window:
            pending[nxt_submit] = submit(nxt_submit)
            nxt_submit += 1
        i, r = wait_one(pending)
        del pending[i]
        ready[i] = r
        completed += 1
        if done is not None:
            done(completed, total)
        while nxt_yield in ready:
            yield ready.pop(nxt_yield)
            nxt_yield += 1


class PoolExecutor(Executor):
    """A process pool on this host (``concurrent.futures``), one process per core."""

    def __init__(self, workers: int | None = None, notes=()):
        super().__init__("local", max(1, workers or os.cpu_count() or 1), list(notes))
        self._pool = None

    def _get(self):
        if self._pool is None:
            import multiprocessing as mp
            from concurrent.futures import ProcessPoolExecutor

            ctx = mp.get_context("fork") if "fork" in mp.get_all_start_methods() else None
            self._pool = ProcessPoolExecutor(max_workers=self.workers, mp_context=ctx)
        return self._pool

    def imap(self, fn, tasks, done=None, shared=None, window=None):
        if len(tasks) <= 1 or self.workers == 1:
            yield from Executor.imap(self, fn, tasks, done, shared)
            return
        from concurrent.futures import FIRST_COMPLETED, wait

        pool = self._get()
        args = (lambda t: t) if shared is None else (lambda t: (shared, *t))

        def wait_one(pending):
            inv = {f: i for i, f in pending.items()}
            fin, _ = wait(list(inv), return_when=FIRST_COMPLETED)
            f = min(fin, key=lambda f: inv[f])
            return inv[f], f.result()

        yield from _ordered(lambda i: pool.submit(fn, *args(tasks[i])), wait_one, tasks, done,
                            window or 4 * self.workers)

    def close(self):
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            self._pool = None


#: The Dask setting that :class:`DaskExecutor` unsets for its embedded cluster's workers (set it to
#: null in the Dask config of ``dask worker`` for the same effect on a cluster of your own).
NO_TRIM = "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_"


class DaskExecutor(Executor):
    """Tasks on a Dask cluster: an embedded ``LocalCluster`` or an existing scheduler.

    ``shared`` (the inputs common to every task) is sent once, as the pickled argument of one
    task that every other task depends on, not scattered: the scheduler keeps that task, so when
    the only worker holding ``shared`` dies it recomputes it (scattered data would be lost and every
    dependent task cancelled).  A task whose worker dies is rerun by the scheduler on another worker
    (``retries`` more times on errors).
    """

    def __init__(self, address: str | None = None, workers: int | None = None, retries: int = 2,
                 timeout_s: float = 10.0, notes=()):
        import dask
        from distributed import Client, LocalCluster

        self._cluster = None
        if address is None:
            n = max(1, workers or os.cpu_count() or 1)
            # the workers keep glibc's own malloc thresholds: Dask sets MALLOC_TRIM_THRESHOLD_=65536
            # for them, which makes every large array of a chunk a fresh mmap, zeroed page by page
            # (a 157-sample chunk of the Gadi batch: 0.27 s instead of 0.205 s, as in a plain process);
            # the nannies read this when they are made, so a restarted worker keeps it
            with dask.config.set({NO_TRIM: None}):
                self._cluster = LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                             dashboard_address=":0", host="127.0.0.1", silence_logs=40)
            self._client = Client(self._cluster, set_as_default=False)
            name = "cluster"
        else:
            try:
                self._client = Client(address, timeout=timeout_s, set_as_default=False)
            except (OSError, TimeoutError) as e:
                raise ConfigError(f"cannot reach the Dask scheduler at {address} ({type(e).__name__}: {e})",
                                  "--scheduler") from None
            n = len(self._client.scheduler_info().get("workers", {}))
            if n == 0:
                self._client.close()
                raise ConfigError(f"the Dask scheduler at {address} has no workers", "--scheduler")
            name = address
        super().__init__(name, n, list(notes))
        self.retries = retries

    @property
    def client(self):
        return self._client

    def imap(self, fn, tasks, done=None, shared=None, window=None):
        from distributed import as_completed

        client = self._client
        head = () if shared is None else (
            client.submit(pickle.loads, pickle.dumps(shared, protocol=pickle.HIGHEST_PROTOCOL),
                          pure=False, retries=self.retries),)
        seq = None
        order = {}

        def submit(i):
            nonlocal seq
            f = client.submit(fn, *head, *tasks[i], pure=False, retries=self.retries)
            order[f.key] = i
            if seq is None:
                seq = as_completed([f], loop=client.loop)
            else:
                seq.add(f)
            return f

        resubmitted = {}

        def wait_one(pending):
            while True:
                f = next(seq)
                i = order.pop(f.key)
                if f.status == "cancelled" and resubmitted.get(i, 0) <= self.retries:
                    # the scheduler dropped the task (e.g. it lost this client for a moment): a task
                    # is pure, so running it again gives the same rows, and only one result is kept
                    resubmitted[i] = resubmitted.get(i, 0) + 1
                    pending[i] = submit(i)
                    continue
                r = f.result()
                f.release()
                return i, r

        yield from _ordered(submit, wait_one, tasks, done, window or 4 * max(1, self.workers))

    def close(self):
        if getattr(self, "_client", None) is not None:
            self._client.close()
            self._client = None
        if self._cluster is not None:
            self._cluster.close()
            self._cluster = None


def make_executor(scheduler: str | None = None, tasks: int | None = None, workers: int | None = None,
                  default: str = "cluster") -> Executor:
    """The executor for ``--scheduler`` (or ``STRONGARM_SCHEDULER`` when None).

    ``scheduler``: ``tcp://HOST:PORT`` (an existing Dask scheduler), ``cluster`` (an embedded
    ``LocalCluster``), ``local`` (the process pool), ``serial``; None or empty: ``default`` --
    ``"cluster"`` (batches: the embedded cluster when the dask extra is installed, else the process
    pool with a note) or ``"local"`` (sweeps of many light tasks, where starting a cluster, 1-10 s,
    would cost more than the work).  A single task runs in this process unless a scheduler is
    named.
    """
    field_ = "--scheduler"
    if scheduler is None:
        scheduler = os.environ.get(SCHEDULER_ENV) or None
        field_ = SCHEDULER_ENV if scheduler else field_
    if scheduler is not None:
        scheduler = scheduler.strip()
    if scheduler == "serial":
        return SerialExecutor()
    if scheduler == "local":
        return PoolExecutor(workers)
    if scheduler not in (None, "", "cluster") and not _ADDRESS.match(scheduler):
        raise ConfigError(f"expected tcp://HOST:PORT, 'cluster', 'local' or 'serial', got {scheduler!r}", field_)
    have = dask_available()
    if scheduler not in (None, "", "cluster"):
        if not have:
            raise ConfigError("a Dask scheduler needs the dask extra: pip install 'strongarm[dask]'", field_)
        try:
            return DaskExecutor(scheduler, notes=[f"tasks ran on the Dask scheduler at {scheduler}"])
        except ConfigError as e:
            raise ConfigError(e.message, field_) from None
    if scheduler == "cluster":
        if not have:
            raise ConfigError("an embedded cluster needs the dask extra: pip install 'strongarm[dask]'", field_)
        return DaskExecutor(None, workers)
    if tasks is not None and tasks <= 1:
        return SerialExecutor()
    if default == "local":
        return PoolExecutor(workers if tasks is None else min(tasks, workers or os.cpu_count() or 1))
    if not have:
        return PoolExecutor(workers, notes=[NO_DASK_NOTE])
    return DaskExecutor(None, workers)
