"""The two-process UDP hardware-in-the-loop harness, run from Python: timing statistics are
reported, the per-tick log parses, and the log replays through `simulate --replay`."""

import shutil

import numpy as np
import pytest

from strongarm import hil
from strongarm.config import load_example
from strongarm.errors import InputError
from strongarm.sim.inputs import load_csv
from strongarm.sim.run import simulate_config

pytestmark = pytest.mark.skipif(shutil.which("cmake") is None, reason="cmake is not installed: sa_hil cannot be built")

TIMING = {"DEADLINE", "WATCHDOG", "STALE_SAMPLE", "SAMPLES_LOST", "CLOCK"}


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    csv_path = tmp_path_factory.mktemp("hil") / "hil.csv"
    return hil.run_hil(duration=2.0, csv_path=csv_path)


def test_hil_runs_two_processes_and_reports_loop_timing(run):
    assert run.returncode == 0, run.stdout + run.stderr
    s = run.stats
    for loop in ("plant", "controller"):
        st = s[loop]
        assert st["nominal_ms"] == 1.0 and st["periods"] >= 1900
        assert 0.0 <= st["within_100us_pct"] <= 100.0
        # one quantile definition (nearest rank; the histogram's never above the exact maximum): the order
        # holds on any host, loaded or not; no timing figure is asserted here (see benchmarks/, sa_bench)
        assert st["p50_us"] <= st["p99_us"] <= st["p999_us"] <= st["max_us"]
        assert st["missed"] >= 0
    assert s["samples_sent"] >= 1900 and s["commands_received"] >= 0.9 * s["samples_sent"]
    assert s["steps"] >= 1900 and s["step_p50_ns"] > 0 and s["latency_p50_us"] > 0
    # a loaded host may latch a timing fault; any other fault is a failure
    assert set(s["faults"]) <= TIMING, s["faults"]
    assert s["reached_active"] or s["faults"]


def test_hil_log_is_per_tick_and_replays(run, tmp_path):
    d = hil.read_hil_csv(run.csv_path)
    n = len(d["t_s"])
    assert n >= 1800
    assert np.all(np.diff(d["tick"]) == 1) and d["tick"][0] == 1
    assert np.all(np.isfinite(d["f_eh"])) and np.all(np.isfinite(d["command"]))
    assert np.all(np.diff(d["t_s"]) >= 0)
    # the log itself reads as a replay input with its own time column (when the controller's wall
    # clock, printed to the microsecond, never repeats) ...
    if np.all(np.diff(d["t_s"]) > 0):
        t, f = load_csv(run.csv_path, "f_eh", "t_s")
        assert len(f) == n
    # ... and converted to the plant's sample grid (column t) it drives `strongarm simulate --replay`
    rep = hil.to_replay_csv(run.csv_path, tmp_path / "replay.csv")
    t, f = load_csv(rep, "f_eh")
    assert np.all(np.diff(t) > 0) and t[0] == 0.0 and len(f) >= 0.95 * n
    sim = simulate_config(load_example("gadi2013"), replay=rep, duration=1.5)
    assert sim.result.t[-1] == pytest.approx(1.5)
    assert all(np.all(np.isfinite(v)) for v in sim.result.signals.values())


def test_hil_stats_parser_and_bad_logs(tmp_path):
    assert hil.parse_hil_stats("nothing here") == {}
    bad = tmp_path / "bad.csv"
    bad.write_text("t,f_eh\n0,1\n")
    with pytest.raises(InputError, match="not a HIL log"):
        hil.read_hil_csv(bad)
    with pytest.raises(InputError, match=r"^duration: must be in \(0, 3600\]"):
        hil.run_hil(duration=0.0)
