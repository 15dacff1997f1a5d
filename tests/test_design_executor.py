"""The robust designer on an executor (issue 11): candidate designs and the adversary's people run as
tasks, serially, on the process pool, on an embedded Dask LocalCluster and on a separate scheduler,
and the design is the same, bit for bit, on every one.  Servers are started here and stopped by PID.
Nothing here asserts a time."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from strongarm.design.adversary import worst_people, worst_person
from strongarm.design.builder import Builder
from strongarm.design.objectives import Static
from strongarm.design.requirements import DelayMargin, Stability
from strongarm.design.search import Margin, ObjectiveValue, Problem, robust_search
from strongarm.design.uncertainty import UncertaintySet, parse_human
from strongarm.design.variables import parse_tune
from strongarm.executors import Executor, PoolExecutor, SerialExecutor

from daskcluster import cluster as dask_cluster
from daskcluster import cli as _cli

START = {"controller.KA": 125.0, "controller.Kd": 65.0}


def _problem(cfg, executor=None):
    b = Builder(cfg)
    uset = UncertaintySet((parse_human("human.K=-20%:+20%", cfg), parse_human("human.B=-20%:+20%", cfg)))
    prob = Problem(b, [parse_tune("controller.KA=1:300", cfg), parse_tune("controller.Kd=10:200", cfg)], uset,
                   Static(b), [Stability(b), DelayMargin(b, D=0.13)], seed=5, executor=executor)
    prob.popsize, prob.maxiter, prob.max_rounds = 5, 8, 3
    return prob


class Counting:
    """Wraps an executor and counts the tasks it was given (so a test knows they went through it)."""

    def __init__(self, inner):
        self.inner, self.tasks, self.maps = inner, 0, 0
        self.name, self.workers, self.notes = inner.name, inner.workers, inner.notes

    def imap(self, fn, tasks, done=None, shared=None, window=None):
        self.maps += 1
        self.tasks += len(tasks)
        return self.inner.imap(fn, tasks, done, shared, window)


def _fingerprint(prob, res):
    return dict(design=res.design, objective=res.objective, active=res.active, rounds=res.rounds,
                converged=res.converged, evaluations=res.evaluations, notes=res.notes,
                refused=[r.refused for r in prob.requirements], memo=list(prob.builder._memo.items()))


@pytest.fixture(scope="module")
def reference(gadi):
    """The design in this process, with no executor at all (the pre-executor call)."""
    prob = _problem(gadi)
    return _fingerprint(prob, robust_search(prob, START))


def _on(gadi, executor):
    c = Counting(executor)
    prob = _problem(gadi, c)
    fp = _fingerprint(prob, robust_search(prob, START))
    # every generation of the outer search and both adversary phases went through the executor
    assert c.maps >= prob.maxiter and c.tasks >= c.maps * 4
    return fp


def test_serial_executor_gives_the_reference_design(gadi, reference):
    fp = _on(gadi, SerialExecutor())
    assert fp == reference
    assert reference["converged"] and reference["rounds"] >= 1


def test_process_pool_gives_the_same_design(gadi, reference):
    with PoolExecutor(2) as ex:
        assert _on(gadi, ex) == reference


def test_embedded_dask_cluster_gives_the_same_design(gadi, reference):
    pytest.importorskip("distributed")
    from strongarm.executors import DaskExecutor

    with DaskExecutor(None, 2) as ex:
        assert ex.workers == 2
        pids = set(ex.client.run(os.getpid).values())
        assert len(pids) == 2 and os.getpid() not in pids  # separate worker processes
        assert _on(gadi, ex) == reference


class _Reversed(Executor):
    """Finishes tasks in reverse order (results still yielded in task order, like every executor)."""

    def imap(self, fn, tasks, done=None, shared=None, window=None):
        out = [fn(*t) if shared is None else fn(shared, *t) for t in reversed(tasks)]
        yield from reversed(out)


def test_completion_order_does_not_change_the_design(gadi, reference):
    assert _on(gadi, _Reversed()) == reference


def test_worst_people_as_tasks_equals_each_figure_alone(gadi):
    """The batched adversary (all figures' points in one map, all local searches in another) finds,
    for each figure, exactly what the one-figure adversary finds."""
    from strongarm.design.parallel import Evaluations

    prob = _problem(gadi)
    design = {"controller.KA": 180.0, "controller.Kd": 40.0}
    ev = Evaluations(prob, PoolExecutor(2))
    try:
        figs = [Margin(r, design) for r in ev.lean.requirements] + [ObjectiveValue(ev.lean.objective, design)]
        many = worst_people(figs, prob.uset, seed=3, mapper=ev.mapper((figs, prob.uset)))
    finally:
        ev.executor.close()
    fresh = _problem(gadi)
    alone = [worst_person(lambda p, r=r: r.evaluate(design, p), fresh.uset, seed=3) for r in fresh.requirements]
    alone.append(worst_person(lambda p: fresh.objective.value(design, p), fresh.uset, seed=3))
    assert many == alone
    assert ev.tasks > len(figs)  # phase 1 and the local searches were tasks
    # the parent's memo holds every look-up the tasks made (the certificate's checks reuse them)
    assert len(prob.builder._memo) > 0


# --- the CLI: --scheduler, on a separate scheduler with two workers ---------------------------------

CLI = ["design", "gadi2013", "--tune", "controller.KA=1:300", "--human", "human.K=-20%:+20%", "--delay-margin", "0.13",
       "--seed", "2", "--samples", "4", "--json"]


def _comparable(stdout: str) -> dict:
    d = json.loads(stdout)
    return {k: d[k] for k in ("design", "objective", "worst_person", "requirements", "verified", "search")}


def test_cli_on_a_separate_scheduler_equals_serial(tmp_path):
    pytest.importorskip("distributed")
    with dask_cluster(tmp_path) as (addr, _):
        from distributed import Client

        serial = _cli(CLI + ["--scheduler", "serial"])
        assert serial.returncode == 0, serial.stderr
        remote = _cli(CLI + ["--scheduler", addr])
        assert remote.returncode == 0, remote.stderr
        assert _comparable(remote.stdout) == _comparable(serial.stdout)
        assert any(addr in n for n in json.loads(remote.stdout)["notes"])
        # the workers did the work: both ran tasks of this design
        with Client(addr, timeout=60, set_as_default=False) as c:
            counts = c.run(lambda dask_worker: dask_worker.state.executed_count)
        assert len(counts) == 2 and all(n > 0 for n in counts.values()), counts


def test_cli_bad_scheduler_is_one_line_exit_2():
    p = _cli(CLI + ["--scheduler", "nowhere:12"])
    assert p.returncode == 2
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "--scheduler" in lines[0] and "Traceback" not in p.stderr


def test_lean_problem_pickles_without_the_parents_caches(gadi):
    import pickle

    from strongarm.design.parallel import lean

    prob = _problem(gadi, SerialExecutor())
    for K in np.linspace(3.2, 4.8, 20):
        prob.requirements[0].evaluate(START, {"human.K": float(K)})
    small = lean(prob)
    assert len(prob.builder._memo) == 20 and len(small.builder._memo) == 0
    assert small.requirements[0].builder is small.builder and small.objective.builder is small.builder
    assert small.executor is None and small.progress is None
    back = pickle.loads(pickle.dumps(small))
    assert back.requirements[1].builder is back.builder


def test_a_builder_that_has_built_systems_still_pickles_as_its_config(gadi):
    """A Dask worker may serialise the shared problem to hand it to another worker after tasks have
    filled its builder's caches (systems hold closures) -- and while a task is running in it."""
    import pickle

    from strongarm.design.parallel import _Shared, lean

    small = lean(_problem(gadi))
    small.requirements[1].evaluate(START, {"human.K": 4.0})
    small.builder.memo = lambda *a: None  # as while a task runs (the memo wrapper is installed)
    assert len(small.builder._systems) == 1
    back = pickle.loads(pickle.dumps(_Shared(small, ())))
    del small.builder.memo
    b = back.prob.builder
    assert b is back.prob.requirements[1].builder and not b._systems and not b._memo and not b._cfgs
    assert back.prob.requirements[1].evaluate(START, {"human.K": 4.0}) == small.requirements[1].evaluate(
        START, {"human.K": 4.0})
