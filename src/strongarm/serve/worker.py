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
import multiprocessing as mp
import threading
from dataclasses import dataclass

__all__ = ["Cancelled", "TaskError", "Background"]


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


def _noop():
    pass


class Background:
    """One child process per slot; :meth:`run` returns its result or raises :class:`Cancelled`."""

    def __init__(self):
        self._ctx = mp.get_context("forkserver")
        self._ctx.set_forkserver_preload(["strongarm.serve.panels", "strongarm.analysis.delays"])
        self._procs: dict[str, mp.Process] = {}
        self._lock = threading.Lock()

    def warm(self) -> None:
        """Start the fork server now (it imports strongarm once, seconds on a busy machine), so
        the first heavy panel after the page opens does not wait for it."""
        p = self._ctx.Process(target=_noop, daemon=True)
        p.start()
        p.join()

    def cancel(self, slot: str) -> bool:
        """Stop the slot's running task; True if one was running."""
        with self._lock:
            p = self._procs.pop(slot, None)
        if p is not None and p.is_alive():
            p.terminate()
            p.join(1.0)
            return True
        return False

    def close(self):
        for slot in list(self._procs):
            self.cancel(slot)

    async def run(self, slot: str, fn_name: str, source: str, variant, sets, kwargs: dict, on_progress=None):
        self.cancel(slot)
        recv, send = self._ctx.Pipe(duplex=False)
        kwargs = dict(kwargs)
        if on_progress is not None:
            kwargs["_progress"] = True
        p = self._ctx.Process(target=_child, args=(send, fn_name, source, variant, list(sets), kwargs), daemon=True)
        with self._lock:
            self._procs[slot] = p
        p.start()
        send.close()
        loop = asyncio.get_running_loop()
        try:
            while True:
                try:
                    msg = await loop.run_in_executor(None, recv.recv)
                except (EOFError, OSError):
                    raise Cancelled() from None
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
            p.join(0.5)
        if msg[0] == "ok":
            return msg[1]
        raise TaskError(msg[1], msg[2])
