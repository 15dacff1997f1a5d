"""Background computations that a newer request cancels.

Heavy panels (all parameter intervals, the root locus, the two-delay map, a
design search) run in a child process, one per *slot*.  A new request for a
slot terminates the process still working on the old one, so the server never
spends a core on an answer nobody will see, and a long computation can be
stopped for real (a thread cannot be).  Children come from a fork server that
has imported strongarm once, so a task starts in milliseconds.

A task is ``(function name in strongarm.serve.panels, config source, variant,
overrides, keyword arguments)``: the child reloads the config through the same
validation as the CLI, so nothing but plain data crosses the pipe.
"""

from __future__ import annotations

import asyncio
import contextlib
import functools
import multiprocessing as mp
import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import orjson

__all__ = ["Cancelled", "TaskError", "Background", "Side", "encode"]


def encode(data) -> str:
    """``data`` as compact JSON text, by orjson (a simulated run's 4000 numbers in a tenth of the
    time of :mod:`json`, on the cores the page's other parts are computed on): plain JSON, numpy
    arrays and scalars directly, NaN and infinity as null (as
    :func:`strongarm.report.jsonout.clean` writes them); anything else (complex numbers, keys
    that are not strings) through ``clean`` first."""
    try:
        return orjson.dumps(data, option=orjson.OPT_SERIALIZE_NUMPY).decode()
    except TypeError:  # orjson.JSONEncodeError is a TypeError
        from ..report.jsonout import clean

        return orjson.dumps(clean(data)).decode()


class Cancelled(Exception):
    """The task was superseded by a newer request or cancelled by the page."""


@dataclass
class TaskError(Exception):
    """A task failed with a strongarm error (``field``, ``message``) or a bug (``field`` None)."""

    field: str | None
    message: str

    def __str__(self):
        return f"{self.field}: {self.message}" if self.field else self.message


def _child(conn, fn_name, source, variant, sets, kwargs):
    import warnings

    import numpy as np

    from ..config import load_config
    from ..errors import StrongarmError
    from . import panels

    warnings.simplefilter("ignore", RuntimeWarning)
    try:
        with np.errstate(all="ignore"):
            cfg = load_config(source, sets, variant)
            fn = getattr(panels, fn_name)
            if kwargs.pop("_progress", False):
                kwargs["progress"] = lambda done, total, partial=None: conn.send(("progress", done, total, partial))
            conn.send(("ok", fn(cfg, **kwargs)))
    except StrongarmError as e:
        conn.send(("error", e.field, e.message))
    except (np.linalg.LinAlgError, OverflowError, FloatingPointError) as e:
        conn.send(("error", None, f"numerical failure ({type(e).__name__}: {e}); are the parameters in a physical range?"))
    except Exception as e:  # a bug: reported, never hidden
        conn.send(("error", None, f"internal error: {type(e).__name__}: {e}"))
    finally:
        conn.close()


#: Imported once by the fork server, so that no task pays for them (half a second on a busy machine):
#: what the panels' functions import when they run.
PRELOAD = ("strongarm.serve.panels", "strongarm.config", "strongarm.analysis", "strongarm.analysis.delays",
           "strongarm.analysis.delay_study", "strongarm.analysis.exact", "strongarm.analysis.small_gain",
           "strongarm.analysis.intervals", "strongarm.analysis.quick", "strongarm.analysis.sampled",
           "strongarm.report.jsonout", "strongarm.sim.run")


def _noop():
    pass


def _spare(conn):
    """A child started before its task (see :class:`Background`): it waits for one task on
    ``conn``, runs it as :func:`_child` does and sends the result on the same pipe."""
    _name("strongarm-task")
    try:
        task = conn.recv()
    except (EOFError, OSError):
        return
    if task is None:
        conn.close()
        return
    _child(conn, *task)


def _name(name: str) -> None:
    """Name this process ``name`` where ``ps``, ``top`` and the benchmark see it (Linux's
    ``/proc/self/comm``, 15 characters; elsewhere nothing)."""
    with contextlib.suppress(OSError):
        with open("/proc/self/comm", "w") as f:
            f.write(name[:15])


def _reap(p) -> None:
    """Wait for a terminated child in a thread of its own (it ends in milliseconds, but an event
    loop must not wait even that long, and a child is never left a zombie)."""
    threading.Thread(target=p.join, args=(2.0,), daemon=True, name="reaper").start()


#: A keyword argument of a side task whose value the server sends while the task runs (see
#: :meth:`Side.run`): the task gets a callable that waits for it.
LATER = "__later__"


def _later(conn, tid: int, key: str):
    """In a side process: wait for the value of ``key`` of task ``tid`` (``(LATER, tid, key,
    value)``); a value of an earlier task (one that ended without asking) is skipped."""
    while True:
        msg = conn.recv()
        if msg is None:
            raise EOFError
        if msg[0] == LATER and msg[1] == tid and msg[2] == key:
            return msg[3]


def _side_loop(conn, nice: int = 0, name: str = "strongarm-side"):
    """A persistent child: runs generator functions of :mod:`strongarm.serve.panels`, one task at a
    time, sending each ``(part, data)`` as it is yielded, ``data`` as JSON text (:func:`encode`: the
    server forwards it to the page as it is, instead of unpickling and encoding it again under the
    GIL its event loop needs), at ``nice`` more niceness than the server; named ``name``
    (:func:`_name`)."""
    import os
    import warnings

    import numpy as np

    from ..config import load_config
    from ..errors import StrongarmError
    from . import panels

    warnings.simplefilter("ignore", RuntimeWarning)
    _name(name)
    if nice:
        os.nice(nice)
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        if task[0] == LATER:  # a value for a task that ended without asking for it
            continue
        tid, fn_name, source, variant, sets, kwargs = task
        for k, v in kwargs.items():
            if isinstance(v, str) and v == LATER:  # sent while the task runs: read when the task asks for it
                kwargs[k] = functools.partial(_later, conn, tid, k)
        try:
            with np.errstate(all="ignore"):
                cfg = load_config(source, sets, variant)
                for part, data in getattr(panels, fn_name)(cfg, **kwargs):
                    conn.send(("part", tid, part, encode(data)))
            conn.send(("done", tid))
        except StrongarmError as e:
            conn.send(("error", tid, e.field, e.message))
        except (np.linalg.LinAlgError, OverflowError, FloatingPointError) as e:
            conn.send(("error", tid, None, f"numerical failure ({type(e).__name__}: {e}); are the parameters in a "
                                           "physical range?"))
        except Exception as e:  # a bug: reported, never hidden
            conn.send(("error", tid, None, f"internal error: {type(e).__name__}: {e}"))


class Side:
    """One persistent child process that computes some parts of a cheap request while the server
    computes the others (the server keeps two: the delay study and the run, each on its own).  A persistent
    process, not one per request: starting one would cost more than the parts.  Tasks run one at
    a time, in order; a task's messages carry its number, so nothing of an abandoned one is taken
    for a later one's."""

    def __init__(self, ctx, nice: int = 0, name: str = "strongarm-side"):
        self._ctx = ctx
        self._nice = nice
        self._name = name
        self._proc = None
        self._conn = None
        self._n = 0
        self._lock = None  # an asyncio.Lock, made in the loop that uses it
        self._start = threading.Lock()
        # its own thread reads the pipe: never one of the event loop's default pool, where the
        # server's cheap parts may all be waiting for this very process's delay study
        self._reader = ThreadPoolExecutor(max_workers=1, thread_name_prefix="side-reader")

    def _ensure(self):
        with self._start:
            if self._proc is None or not self._proc.is_alive():
                mine, theirs = self._ctx.Pipe(duplex=True)
                self._proc = self._ctx.Process(target=_side_loop, args=(theirs, self._nice, self._name), daemon=True)
                self._proc.start()
                theirs.close()
                self._conn = mine

    def _kill(self):
        with self._start:
            p, c = self._proc, self._conn
            self._proc = self._conn = None
        if p is not None:
            p.terminate()
            _reap(p)
        if c is not None:
            c.close()

    def warm(self) -> None:
        self._ensure()

    async def run(self, fn_name: str, source: str, variant, sets, kwargs: dict, on_part, later: dict | None = None):
        """Run ``panels.<fn_name>(cfg, **kwargs)`` there; ``await on_part(part, text)`` for each part
        (``text``: its data as JSON).  ``later``: keyword arguments whose values are not known yet,
        each an awaitable: the task starts at once, and gets a callable for each that waits for its
        value, sent when it resolves (whatever it resolves to, an exception as None: the task must
        never wait for ever)."""
        if self._lock is None:
            self._lock = asyncio.Lock()
        loop = asyncio.get_running_loop()
        async with self._lock:
            self._ensure()
            self._n += 1
            tid = self._n
            conn = self._conn
            conn.send((tid, fn_name, source, variant, list(sets), dict(kwargs) | {k: LATER for k in later or {}}))
            feeds = {k: asyncio.ensure_future(self._feed(conn, tid, k, v)) for k, v in (later or {}).items()}
            try:
                await self._read(loop, conn, tid, on_part)
            finally:
                for k, f in feeds.items():
                    if not f.done():  # abandoned before its value came: the task gets None, so it ends
                        f.cancel()
                        with contextlib.suppress(OSError, ValueError):
                            conn.send((LATER, tid, k, None))

    async def _feed(self, conn, tid: int, key: str, awaitable):
        """Send task ``tid`` the value of ``key`` once ``awaitable`` has it."""
        try:
            value = await awaitable
        except Exception:  # noqa: BLE001 - the task computes it itself
            value = None
        with contextlib.suppress(OSError, ValueError):
            conn.send((LATER, tid, key, value))

    async def _read(self, loop, conn, tid: int, on_part):
        """Task ``tid``'s messages, until it is done."""
        while True:
            try:
                msg = await loop.run_in_executor(self._reader, conn.recv)
            except (EOFError, OSError):
                self._kill()
                raise TaskError(None, "internal error: the side process stopped") from None
            except asyncio.CancelledError:
                # abandoned (a newer request, a closed page): the process goes on with this task, and
                # the reader thread's pending read takes its next message, so the next task's reads
                # queue behind it and skip the rest of this one by its number; restarting the
                # process instead would cost the next request tens of ms
                raise
            if msg[1] != tid:
                continue  # the rest of an abandoned task
            if msg[0] == "part":
                await on_part(msg[2], msg[3])
            elif msg[0] == "done":
                return
            else:
                raise TaskError(msg[2], msg[3])

    def close(self):
        if self._proc is not None and self._proc.is_alive():
            with contextlib.suppress(OSError, ValueError):
                self._conn.send(None)
            self._proc.join(1.0)
        self._kill()
        self._reader.shutdown(wait=False)


#: The niceness the simulation's side process adds: with three busy processes on two cores it
#: yields to the server and the delay study.  (The page draws the reply when all of it has come;
#: niceness 0 was measured no faster then.)
SIM_NICE = 5

#: How many idle children :class:`Background` keeps started ahead of the tasks.
SPARES = 2


class Background:
    """One child process per slot; :meth:`run` returns its result or raises :class:`Cancelled`.

    Starting a child from the fork server takes tens of milliseconds (more on a busy machine),
    most of the time to the first drawing of a small map; so up to :data:`SPARES` children are
    started ahead, each waiting for one task, and a task goes to one of them (a new one is
    started after each task, when the cores are free again).  A cancelled task's child is
    terminated as before: a spare is never reused."""

    def __init__(self):
        self._ctx = mp.get_context("forkserver")
        self._ctx.set_forkserver_preload(list(PRELOAD))
        self._procs: dict[str, mp.Process] = {}
        self._stopped: set = set()  # the pids of the children :meth:`cancel` terminated
        self._lock = threading.Lock()
        self._spares: list = []  # (process, connection) started ahead, idle
        self._starting = 0  # spares being started
        self._closed = False
        # the threads that wait on the children's pipes, one per running task (past 16 at once, a
        # task's reads wait for one to end; the child then waits on its pipe, it is not lost): not
        # the event loop's default pool, which the cheap parts need
        self._readers = ThreadPoolExecutor(max_workers=16, thread_name_prefix="task-reader")
        self.side = Side(self._ctx, name="strongarm-delay")  # the delay study of a cheap request
        # its simulated run, meanwhile, yielding to the others for a core
        self.sim = Side(self._ctx, nice=SIM_NICE, name="strongarm-sim")

    def warm(self) -> None:
        """Start the fork server now (it imports strongarm once, seconds on a busy machine), so
        the first heavy panel after the page opens does not wait for it; then the spares."""
        p = self._ctx.Process(target=_noop, daemon=True)
        p.start()
        p.join()
        self.side.warm()
        self.sim.warm()
        self._replenish()

    def _start_child(self):
        mine, theirs = self._ctx.Pipe(duplex=True)
        p = self._ctx.Process(target=_spare, args=(theirs,), daemon=True)
        p.start()
        theirs.close()
        return p, mine

    def _replenish(self) -> None:
        """Start children until :data:`SPARES` wait (none once closed)."""
        while True:
            with self._lock:  # counting the ones being started by other threads
                if self._closed or len(self._spares) + self._starting >= SPARES:
                    return
                self._starting += 1
            try:
                pc = self._start_child()
            finally:
                with self._lock:
                    self._starting -= 1
            with self._lock:
                if not self._closed:
                    self._spares.append(pc)
                    continue
            pc[0].terminate()
            pc[1].close()
            return

    def _take(self):
        """An idle started child (a spare if one is alive, else a new one)."""
        with self._lock:
            while self._spares:
                p, c = self._spares.pop(0)
                if p.is_alive():
                    return p, c
                c.close()
        return self._start_child()

    def _after(self, p) -> None:
        """After a task: wait for its child to end, then start a spare for the next one."""
        p.join(0.5)
        self._replenish()

    def cancel(self, slot: str) -> bool:
        """Stop the slot's running task; True if one was running."""
        with self._lock:
            p = self._procs.pop(slot, None)
            if p is not None:
                self._stopped.add(p.pid)
        if p is not None and p.is_alive():
            p.terminate()
            _reap(p)  # off the event loop, which calls this
            return True
        return False

    def close(self):
        with self._lock:
            self._closed = True
            spares, self._spares = self._spares, []
        for p, c in spares:
            with contextlib.suppress(OSError, ValueError):
                c.send(None)
            c.close()
            p.join(1.0)
            if p.is_alive():
                p.terminate()
        for slot in list(self._procs):
            self.cancel(slot)
        self.side.close()
        self.sim.close()
        self._readers.shutdown(wait=False)

    async def run(self, slot: str, fn_name: str, source: str, variant, sets, kwargs: dict, on_progress=None):
        self.cancel(slot)
        kwargs = dict(kwargs)
        if on_progress is not None:
            kwargs["_progress"] = True
        p, recv = self._take()
        with self._lock:
            self._procs[slot] = p
        loop = asyncio.get_running_loop()
        try:
            recv.send((fn_name, source, variant, list(sets), kwargs))
        except (OSError, ValueError):  # cancelled meanwhile
            recv.close()
            raise Cancelled() from None
        try:
            while True:
                try:
                    msg = await loop.run_in_executor(self._readers, recv.recv)
                except (EOFError, OSError):
                    with self._lock:
                        ours = p.pid in self._stopped
                    if ours:
                        raise Cancelled() from None
                    p.join(1.0)  # it ended by itself: killed, out of memory, a crash in native code
                    raise TaskError(None, f"internal error: the background process stopped (exit code "
                                          f"{p.exitcode}) before its answer") from None
                if msg[0] == "progress":
                    if on_progress is not None:
                        await on_progress(msg[1], msg[2], msg[3])
                    continue
                break
        finally:
            recv.close()
            with self._lock:
                if self._procs.get(slot) is p:
                    del self._procs[slot]
                self._stopped.discard(p.pid)
            loop.run_in_executor(None, self._after, p)  # off the event loop
        if msg[0] == "ok":
            return msg[1]
        raise TaskError(msg[1], msg[2])
