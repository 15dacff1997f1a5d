"""Scale without Dask servers: the executor interface, per-chunk parameter draws, streamed tables and
exact streamed statistics, the chunk size.  (Real scheduler and workers: test_scale_dask.py.)"""

from __future__ import annotations

import numpy as np
import pytest

from strongarm.config import load_example
from strongarm.errors import ConfigError
from strongarm.executors import Executor, PoolExecutor, SerialExecutor, make_executor
from strongarm.sim import batch as B
from strongarm.sim.batch import chunk_bounds, chunk_size, draw_parameters, run_batch, write_table
from strongarm.sim.streamstats import StreamColumn

SPREADS = ["human.K=30%", "human.d1=0.08:0.12"]


@pytest.fixture(scope="module")
def delayed():
    return load_example("gadi2013", sets=["human.d1=0.12", "human.d2=0.1"])


def test_draws_per_chunk_equal_one_generator_per_spread():
    spreads = [("a", 1.0, 2.0), ("b", -3.0, 5.0), ("c", 0.0, 1e-3)]
    N = 1003
    rng = np.random.default_rng(17)
    whole = {p: rng.uniform(lo, hi, N) for p, lo, hi in spreads}
    for a, b in chunk_bounds(N, 97):
        part = draw_parameters(17, spreads, N, a, b)
        for p in whole:
            assert np.array_equal(part[p], whole[p][a:b])


@pytest.mark.parametrize("n", [1, 2, 7, 1000, 1001])
def test_stream_column_exact_median_min_max(n, tmp_path):
    rng = np.random.default_rng(n)
    v = np.concatenate([rng.standard_normal(n) * 10.0 ** rng.integers(-5, 11, n), [np.nan, np.inf, -np.inf]])
    v[: n // 3] = np.round(v[: n // 3])  # duplicates and zeros
    if n > 4:
        v[1] = -0.0
    c = StreamColumn(folder=str(tmp_path))
    for blk in np.array_split(v, 5):
        c.add(blk)
    f = v[np.isfinite(v)]
    assert c.stats() == dict(min=float(f.min()), median=float(np.median(f)), max=float(f.max()))
    for k in (0, len(f) // 2, len(f) - 1):
        assert c.kth(k) == np.sort(f)[k]
    c.close()
    assert list(tmp_path.iterdir()) == []


def test_stream_column_empty():
    c = StreamColumn()
    c.add([np.nan, np.inf])
    assert c.stats() == dict(min=None, median=None, max=None)
    c.close()


def test_chunk_size_depends_on_the_batch_only():
    assert chunk_size(10, 10.0, 1e-3) == 8
    assert chunk_size(10_000, 10.0, 1e-3) == 157
    assert chunk_size(1_000_000, 10.0, 1e-3) == 250
    # a long recording: the chunk's time series stay within the memory budget
    assert chunk_size(1_000_000, 600.0, 1e-3) * (600_000 // 5 + 1) * 16 * 8 <= 64 * 2**20


class _Recorder(Executor):
    """Serial, but yields the tasks' results only after running them in reverse order."""

    def imap(self, fn, tasks, done=None, shared=None, window=None):
        res = {}
        for k, i in enumerate(reversed(range(len(tasks)))):
            res[i] = fn(shared, *tasks[i])
            if done is not None:
                done(k + 1, len(tasks))
        for i in range(len(tasks)):
            yield res[i]


def test_streamed_table_equals_in_memory_table_on_any_executor(delayed, tmp_path):
    """The streamed -o file equals write_table of the in-memory result, on the serial executor, the local
    pool and one that completes the tasks in reverse; the summaries agree (medians exact)."""
    kw = dict(seed=5, duration=1.0)
    mem = run_batch(delayed, 30, SPREADS, executor=SerialExecutor(), **kw)
    write_table(mem, tmp_path / "mem.csv")
    ref = (tmp_path / "mem.csv").read_bytes()
    assert mem.summary["chunks"] == 4 and len(mem.columns["bounded"]) == 30
    steps = []
    for i, ex in enumerate((SerialExecutor(), PoolExecutor(2), _Recorder("reverse", 1))):
        with ex:
            res = run_batch(delayed, 30, SPREADS, executor=ex, out=tmp_path / f"{i}.csv",
                            progress=lambda d, n: steps.append((i, d, n)), **kw)
        assert (tmp_path / f"{i}.csv").read_bytes() == ref
        assert res.columns == {} and res.parameters == {}
        for k in ("bounded", "unbounded", "undecided", "growth_rate_per_s", "steady_ratio_f_en_f_eh"):
            assert res.summary.get(k) == mem.summary.get(k), k
    r = mem.columns["steady_ratio_f_en_f_eh"]
    assert mem.summary["steady_ratio_f_en_f_eh"]["median"] == float(np.median(r[np.isfinite(r)]))
    for i in range(3):
        mine = [d for j, d, n in steps if j == i]
        assert mine == sorted(mine) and mine[-1] == 30 and len(mine) == 4


def test_failed_stream_leaves_no_file(delayed, tmp_path):
    class Boom(Executor):
        def imap(self, fn, tasks, done=None, shared=None, window=None):
            yield fn(shared, *tasks[0])
            raise ConfigError("worker lost", "test")

    out = tmp_path / "t.csv"
    with pytest.raises(ConfigError, match="worker lost"):
        run_batch(delayed, 30, SPREADS, duration=0.5, executor=Boom(), out=out)
    assert list(tmp_path.iterdir()) == []


def test_pool_imap_keeps_order_and_window():
    with PoolExecutor(2) as ex:
        got = list(ex.imap(pow, [(i, 2) for i in range(40)], window=3))
    assert got == [i * i for i in range(40)]


def test_make_executor_choices(monkeypatch):
    monkeypatch.delenv("STRONGARM_SCHEDULER", raising=False)
    assert make_executor(None, tasks=1).name == "serial"
    assert make_executor("local").name == "local"
    assert make_executor(None, tasks=9, default="local").name == "local"
    with pytest.raises(ConfigError, match=r"^--scheduler: expected tcp://HOST:PORT"):
        make_executor("tcp://nohost")
    with pytest.raises(ConfigError, match=r"^chunk: must be a positive integer"):
        run_batch(load_example("gadi2013"), 3, ["human.K=5%"], chunk=0)


def test_batch_summary_under_numpy_raise(delayed):
    """Regression: summary.growth formed inf - inf in columns with no oscillation (then dropped by
    np.where); under np.seterr(all='raise') (as in these tests) a 0.5 s batch raised FloatingPointError."""
    with np.errstate(all="raise", under="ignore"):
        res = run_batch(delayed, 8, SPREADS, seed=5, duration=0.5, executor=SerialExecutor())
    assert res.summary["samples"] == 8 and len(res.columns["bounded"]) == 8


def test_batch_kernel_equals_single_run_kernel(delayed):
    """Each sample of a native batch (per-sample matrices and delays, the history ring wrapping many
    times: 2 s against a ring of ~130 steps) equals its own single run on the native kernel and on the
    Python engine to 1e-12 relative (of the signal's largest value)."""
    from strongarm.sim.batch import _sample_config, parse_spread
    from strongarm.sim.engine import Batch, simulate
    from strongarm.sim.run import config_input, config_model

    spreads = [parse_spread(s, delayed) for s in SPREADS]
    params = draw_parameters(9, spreads, 5, 0, 5)
    models = [config_model(_sample_config(delayed, params, i), None) for i in range(5)]
    stack = lambda name: np.stack([getattr(m.plant, name) for m in models])
    batch = Batch(5, stack("Lx"), stack("Ld"), stack("Lr"), stack("Ax"), stack("Bd"), stack("Br"),
                  np.stack([m.plant.delay_seconds(m.delays) for m in models]))
    human = config_input(delayed)
    res = simulate(models[0], human, None, duration=2.0, batch=batch, engine="native", threads=2)
    assert "native" in res.method
    for i in (0, 3, 4):
        one = simulate(models[i], human, None, duration=2.0, engine="native")
        py = simulate(models[i], human, None, duration=2.0, engine="python") if i == 3 else None
        for k, v in res.signals.items():
            ref = one.signals[k]
            scale = max(np.max(np.abs(ref)), 1e-300)
            assert np.max(np.abs(v[:, i] - ref)) <= 1e-12 * scale, k
            if py is not None:
                assert np.max(np.abs(py.signals[k] - ref)) <= 1e-12 * scale, k


def test_stability_grid_tiled_on_executors_equals_one_call():
    """Tiles of rows on the local pool equal the tiles in this process exactly, and the verdicts and
    rightmost real parts of one stability_grid call over the whole grid."""
    from strongarm.analysis.delays import stability_grid, stability_grid_tiled
    from strongarm.delay import QPoly

    s = QPoly([1.0, 0.0])
    d1, d2 = QPoly.delay("d1"), QPoly.delay("d2")
    P = s * s + 0.3 * s + 1.0 + 0.4 * d1 + 0.5 * s * d2
    a1, a2 = np.linspace(0, 6, 13), np.linspace(0, 4, 9)
    whole = stability_grid(P, a1, a2)
    here = stability_grid_tiled(P, a1, a2, rows_per_task=4)
    with PoolExecutor(2) as ex:
        there = stability_grid_tiled(P, a1, a2, executor=ex, rows_per_task=4)
    assert np.array_equal(here.stable, there.stable) and np.array_equal(here.max_real, there.max_real)
    assert np.array_equal(here.stable, whole.stable) and 0 < whole.stable.sum() < whole.stable.size
    assert np.allclose(here.max_real, whole.max_real, rtol=1e-9, atol=1e-12)
    assert here.stable.shape == (13, 9) and any("4 tiles" in n for n in here.notes)


def test_delay_only_spread_builds_one_model_per_chunk_with_the_same_table(delayed, monkeypatch):
    """Spreading only delays: the plant matrices are built once per chunk (and checked against the
    chunk's last sample built in full); the columns equal those of building every sample, exactly."""
    from strongarm.sim import batch as B
    from strongarm.sim import run as R

    spreads = [B.parse_spread(s, delayed) for s in ("human.d1=0.08:0.12", "human.d2=10%")]
    job = B._plan(delayed, 24, ["human.d1=0.08:0.12", "human.d2=10%"], 3, 1.5, None, None, None, 24, 5)["job"]
    assert job["spreads"] == tuple(spreads)
    calls = []
    real = R.config_model
    monkeypatch.setattr(R, "config_model", lambda *a, **k: calls.append(1) or real(*a, **k))
    shared = B._chunk_task(job, 0, 24, 1)
    assert len(calls) == 2  # the first and the last sample
    full = B._chunk_task(dict(job, share_delays=False), 0, 24, 1)
    assert len(calls) == 2 + 24
    for k in full[1]:
        assert np.array_equal(shared[1][k], full[1][k], equal_nan=True), k
    # a spread of a non-delay parameter is built sample by sample
    job2 = B._plan(delayed, 6, SPREADS, 3, 0.5, None, None, None, 6, 5)["job"]
    calls.clear()
    B._chunk_task(job2, 0, 6, 1)
    assert len(calls) == 6


@pytest.mark.parametrize("example, spreads", [
    ("gadi2013", [("human.K", 2.8, 5.2), ("human.d1", 0.08, 0.12)]),
    ("kazerooni_part2", [("human.phi", 1.2, 1.8), ("compensator.Kh", 10.0, 20.0)]),
])
def test_sample_config_equals_a_deep_copy_and_leaves_the_config_alone(example, spreads):
    """The sample's config (new containers only along the spread paths) validates to the model
    a full deep copy gives, and building its model leaves the batch's config untouched."""
    import copy

    from strongarm.config import LoadedConfig, apply_override, load_example, validate
    from strongarm.sim.run import config_model

    cfg = load_example(example)
    before = copy.deepcopy(cfg.raw)
    params = B.draw_parameters(3, spreads, 4, 0, 4)
    for i in range(4):
        c = B._sample_config(cfg, params, i)
        raw = copy.deepcopy(cfg.raw)
        for p in params:
            apply_override(raw, p, float(params[p][i]))
        assert c.raw == raw and c.model == LoadedConfig(raw, validate(raw, cfg.source), cfg.source).model
        config_model(c, None)
        assert cfg.raw == before
    for p in params:
        assert B._path_copy(cfg.raw, [p]) == cfg.raw
