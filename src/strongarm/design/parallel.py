"""Where the design's evaluations run: candidate designs of the outer search and people of the
adversary as tasks of an :class:`~strongarm.executors.Executor` (serial, process pool, Dask).

Every executor gives the same design for a given seed, because

* a task is a pure function of its inputs: a copy of the problem with empty caches
  (:func:`lean`: the same config, requirements and objective, a fresh
  :class:`~strongarm.design.builder.Builder`), the active people and the points to evaluate;
* the task's analyses start from an empty memo, and the task returns, with its result, the log
  of its memo look-ups ``(tag, design, person, value, refusals)``; the parent replays the logs
  into its own builder **in task order** (:func:`replay`), so the parent's memo and the
  requirements' refusal counts are what one process evaluating the tasks in order would have;
* results come back in task order (:meth:`Executor.imap`), whatever order the tasks finish in;
* the serial executor runs the very same tasks on the same lean copy, in this process.

So the only thing an executor changes is where the arithmetic is done.
"""

from __future__ import annotations

import copy
from dataclasses import replace

__all__ = ["Evaluations", "lean", "replay"]


def lean(prob):
    """A copy of ``prob`` for tasks: a fresh builder over the same config (no caches to pickle),
    the requirements and the objective rebound to it, and no progress bar, executor or front."""
    from .builder import Builder

    b = Builder(prob.builder.cfg, max_items=prob.builder.max_items)

    def rebind(o):
        c = copy.copy(o)
        c.builder = b
        return c

    return replace(prob, builder=b, objective=rebind(prob.objective),
                   requirements=[rebind(r) for r in prob.requirements], progress=None, executor=None, spread_front=None)


class _Shared:
    """The inputs common to a map's tasks, as one object, so that they are pickled as one unit
    (the figures' requirements keep pointing at the lean problem's builder in the worker)."""

    def __init__(self, prob, extra: tuple):
        self.prob, self.extra = prob, extra


def _run(shared: _Shared, fn, *task):
    """In a worker: ``fn(*extra, *task)`` on the lean problem, with the log of its memo look-ups."""
    prob, extra = shared.prob, shared.extra
    b = prob.builder
    b._memo.clear()  # a task starts from an empty memo, wherever it runs and whatever ran before it
    reqs = {r.name: r for r in prob.requirements}
    inner = type(b).memo.__get__(b)
    log = []

    def memo(tag, design, person, f):
        r = reqs.get(tag)
        before = r.refused if r is not None else 0
        v = inner(tag, design, person, f)
        log.append((tag, design, person, v, (r.refused - before) if r is not None else 0))
        return v

    b.memo = memo
    try:
        out = fn(*extra, *task)
    finally:
        del b.memo
    return out, log


def replay(prob, log) -> None:
    """Put a task's look-ups into ``prob``'s memo, in order; count the refusals of the look-ups that
    this memo did not already hold (as if this process had run the task itself)."""
    b = prob.builder
    reqs = {r.name: r for r in prob.requirements}
    for tag, design, person, v, refused in log:
        miss = []

        def f(v=v):
            miss.append(True)
            return v

        b.memo(tag, design, person, f)
        if miss and refused and tag in reqs:
            reqs[tag].refused += refused


class Evaluations:
    """Runs a design problem's tasks on an executor (default: serial, in this process).

    ``map(fn, extra, tasks)`` returns ``[fn(*extra, *task) for task in tasks]`` computed on the
    executor, where ``extra`` may hold :attr:`lean` (the problem the tasks' analyses run on); each
    task's memo look-ups are replayed into the parent problem in task order.  ``tasks`` counts the
    tasks submitted (for the notes and the tests).
    """

    def __init__(self, prob, executor=None):
        from ..executors import SerialExecutor

        self.parent = prob
        self.executor = executor if executor is not None else SerialExecutor()
        self.lean = lean(prob)
        self.tasks = 0

    def map(self, fn, extra: tuple, tasks: list) -> list:
        if not tasks:
            return []
        self.tasks += len(tasks)
        out = []
        for res, log in self.executor.imap(_run, [(fn, *t) for t in tasks], shared=_Shared(self.lean, tuple(extra))):
            replay(self.parent, log)
            out.append(res)
        return out

    def mapper(self, extra: tuple):
        """``mapper(fn, tasks)``: :meth:`map` with ``extra`` fixed (the adversary's interface)."""
        return lambda fn, tasks: self.map(fn, extra, tasks)
