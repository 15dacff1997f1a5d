"""The designer's background children: heavy tasks go to children started ahead of them, a
cancelled one is stopped for real, and none outlives the server."""

import asyncio
import json

import pytest

from strongarm.config import load_config
from strongarm.serve import panels
from strongarm.serve.worker import SPARES, Background, Cancelled, encode


def test_tasks_run_in_children_started_ahead_and_none_outlives_close():
    bg = Background()
    try:
        bg.warm()
        spares = [p for p, _ in bg._spares]
        assert len(spares) == SPARES and all(p.is_alive() for p in spares)
        cfg = load_config("kazerooni_part2", [("compensator.Kh", 20.0)])

        async def go():
            ran = []
            task = asyncio.create_task(bg.run("t", "tunables", cfg.source, None, [("compensator.Kh", 20.0)], {}))
            while "t" not in bg._procs:
                await asyncio.sleep(0.001)
            ran.append(bg._procs["t"])
            out = await task
            # a long task cancelled by the slot's next request: its child is terminated, not reused
            slow = asyncio.create_task(bg.run("m", "delay_map", load_config("gadi2013").source, None, [],
                                              {"n": 80, "curve_points": 500}))
            while "m" not in bg._procs:
                await asyncio.sleep(0.001)
            victim = bg._procs["m"]
            await asyncio.sleep(0.05)
            assert bg.cancel("m")
            with pytest.raises(Cancelled):
                await slow
            return ran[0], out, victim

        child, out, victim = asyncio.run(go())
        assert len(bg._spares) <= SPARES  # replenished after each task, never beyond
        assert child in spares  # started before the request
        assert out == panels.tunables(cfg)
        assert not child.is_alive() and not victim.is_alive()
        assert victim not in [p for p, _ in bg._spares]
    finally:
        bg.close()
    assert not bg._spares and not bg._procs
    assert all(not p.is_alive() for p in spares)


def test_the_delay_study_and_the_run_come_from_two_side_processes_and_stop_with_the_server():
    from strongarm.errors import ConfigError

    cfg = load_config("gadi2013", [("controller.KA", 120.0)])
    both = dict(panels.side_parts(cfg))
    assert [p for p, _ in panels.side_parts(cfg, ["delay"])] == ["delay"]
    assert dict(panels.side_parts(cfg, ["simulation"]))["simulation"] == both["simulation"]
    with pytest.raises(ConfigError) as e:
        list(panels.side_parts(cfg, ["delay", "locus"]))
    assert e.value.field == "parts"
    bg = Background()
    try:
        bg.warm()
        procs = [bg.side._proc, bg.sim._proc]
        assert all(p is not None and p.is_alive() for p in procs) and procs[0].pid != procs[1].pid
        import os
        import time

        if os.path.exists(f"/proc/{procs[0].pid}/comm"):  # Linux: each says what it is (ps, top, the benchmark)
            def comm(p):
                for _ in range(200):  # it names itself as it starts
                    name = open(f"/proc/{p.pid}/comm").read().strip()
                    if name.startswith("strongarm-"):
                        return name
                    time.sleep(0.01)
                return name
            assert [comm(p) for p in procs] == ["strongarm-delay", "strongarm-sim"]
        got = {}

        async def on_part(part, text):  # the data as JSON text, forwarded to the page as it is
            got[part] = json.loads(text)

        async def go():
            await asyncio.gather(bg.side.run("side_parts", cfg.source, None, list(cfg.sets), {"parts": ["delay"]}, on_part),
                                 bg.sim.run("side_parts", cfg.source, None, list(cfg.sets), {"parts": ["simulation"]},
                                            on_part))
        asyncio.run(go())
        assert got == {k: json.loads(encode(v)) for k, v in both.items()}
    finally:
        bg.close()
    assert not any(p.is_alive() for p in procs)


def test_encode_writes_what_the_cli_json_writes_for_every_kind_of_value():
    """orjson writes the page's parts: the same values as json.dumps after ``clean`` (what the CLI's
    --json writes), NaN and infinity as null, numpy arrays and scalars, tuples, complex numbers and
    integer keys included."""
    import math

    import numpy as np

    from strongarm.report.jsonout import clean

    data = {"x": [1.0, math.nan, -math.inf, 1e-300, 123456789.123456789], "a": np.array([0.1, np.nan, 2.5e11]),
            "n": np.float64(3.25), "i": np.int64(-7), "b": np.bool_(True), "t": (1, 2.0), "c": 1.5 - 2j,
            "k": {3: "three"}, "s": "text", "none": None, "deep": [{"m": np.arange(3.0)}]}
    got = json.loads(encode(data))
    assert got == json.loads(json.dumps(clean(data)))
    assert got["x"][1] is None and got["x"][2] is None and got["a"][1] is None
    assert got["x"][4] == 123456789.123456789 and got["x"][3] == 1e-300  # every digit kept
    plain = {"p": [0.1, 0.2, 1.0 / 3.0], "q": {"r": [True, None, 2]}}
    assert json.loads(encode(plain)) == plain


def test_a_value_sent_later_reaches_its_own_task_only():
    """The run starts before the verdicts: its reference root (the verdicts' stability result) is
    sent while it runs (``later``).  A value for a task that ended without asking for it is never
    taken by the next task: the run's summary is the one of its own config."""
    from strongarm.analysis.exact import stability
    from strongarm.config import build_system

    cfg = load_config("gadi2013", [("controller.KA", 120.0)])
    other = stability(build_system(load_config("gadi2013", [("controller.KA", 20.0)])))
    own = stability(build_system(cfg))
    assert other.rightmost_root != own.rightmost_root
    want = json.loads(encode(dict(panels.side_parts(cfg, ["simulation"]))["simulation"]))["simulation"]
    assert want["summary"]["rightmost_root"]["re"] == own.rightmost_root.real
    bg = Background()
    try:
        bg.warm()
        runs = []

        async def on_part(part, text):
            if part == "simulation":
                runs.append(json.loads(text)["simulation"])

        async def go():
            loop = asyncio.get_running_loop()
            stale = loop.create_future()
            stale.set_result(other)  # sent at once; this task (the delay study) never asks for it
            await bg.sim.run("side_parts", cfg.source, None, list(cfg.sets), {"parts": ["delay"]}, on_part,
                             later={"stability": stale})
            mine = loop.create_future()
            loop.call_later(0.05, mine.set_result, own)  # while the run is on its way
            await bg.sim.run("side_parts", cfg.source, None, list(cfg.sets), {"parts": ["simulation"]}, on_part,
                             later={"stability": mine})
            failed = loop.create_future()
            failed.set_exception(RuntimeError("the verdicts failed"))  # the run then computes its own
            await asyncio.wait_for(bg.sim.run("side_parts", cfg.source, None, list(cfg.sets),
                                              {"parts": ["simulation"]}, on_part, later={"stability": failed}), 60)

        asyncio.run(go())
        assert runs == [want, want]
    finally:
        bg.close()


def test_an_abandoned_side_task_keeps_its_process_and_the_next_task_gets_its_own_parts():
    """A request abandoned mid-run (a newer one, a closed page) leaves the side process running: the
    next task is answered by the same process (no restart, tens of ms), with its own parts only,
    also when the abandoned task was still waiting for a value sent later (it gets None and ends)."""
    cfgs = [load_config("gadi2013", [("controller.KA", ka)]) for ka in (120.0, 60.0)]
    want = [json.loads(encode(dict(panels.side_parts(c, ["simulation"]))["simulation"]))["simulation"] for c in cfgs]
    assert want[0] != want[1]
    bg = Background()
    try:
        bg.warm()
        pid = bg.sim._proc.pid
        runs = []

        async def on_part(part, text):
            runs.append(json.loads(text)["simulation"])

        async def go():
            loop = asyncio.get_running_loop()
            never = loop.create_future()  # the abandoned task's value never comes
            first = asyncio.create_task(bg.sim.run("side_parts", cfgs[0].source, None, list(cfgs[0].sets),
                                                   {"parts": ["simulation"]}, on_part, later={"stability": never}))
            await asyncio.sleep(0.005)
            first.cancel()
            with pytest.raises(asyncio.CancelledError):
                await first
            for c in cfgs[::-1]:  # the next tasks, in the same process
                runs.clear()
                await asyncio.wait_for(bg.sim.run("side_parts", c.source, None, list(c.sets),
                                                  {"parts": ["simulation"]}, on_part), 120)
                assert runs == [want[cfgs.index(c)]], c.sets

        asyncio.run(go())
        assert bg.sim._proc is not None and bg.sim._proc.pid == pid
    finally:
        bg.close()
