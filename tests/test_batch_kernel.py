"""The batch (lane) kernel against the single-run path, sample by sample.

The single-run path: each sample's own config, model and run through the one-sample C kernel
(``simulate`` without a batch), summarised alone.  The batch path: the chunk's samples through
the lane kernel (``_lanes.c``) in one call.  Every summary column and the recorded time series
must agree to 1e-12 relative (the kernel is built to agree bit for bit)."""

from __future__ import annotations

import numpy as np
import pytest

from strongarm.config import load_example
from strongarm.executors import SerialExecutor
from strongarm.native import available
from strongarm.sim import batch as B
from strongarm.sim.engine import Batch, SimResult, simulate
from strongarm.sim.run import config_input, config_load, config_model, settings
from strongarm.sim.summary import summarize_batch

pytestmark = pytest.mark.skipif(not available(), reason="the native library is not built")

RTOL = 1e-12


def _close(a, b, what):
    a, b = np.asarray(a, float), np.asarray(b, float)
    assert a.shape == b.shape, what
    assert np.array_equal(np.isnan(a), np.isnan(b)), f"{what}: NaN in different places"
    f = ~np.isnan(b)
    scale = np.maximum(np.abs(b[f]), 1e-300)
    err = np.abs(a[f] - b[f]) / scale
    assert err.size == 0 or float(err.max()) <= RTOL, f"{what}: relative difference {float(err.max()):.3g}"


def _single(cfg, params, i, Ts, duration, record_every=5):
    """Sample ``i`` on the single-run path: its own config, model and one-sample kernel run."""
    c = B._sample_config(cfg, params, i)
    st = settings(c)
    m = config_model(c, Ts)
    r = simulate(m, config_input(c), config_load(c), duration=duration, dt=st["dt"], initial=st["initial"],
                 record_every=record_every)
    assert r.method == "rk4 (native kernel)"
    return r


def _columns(r):
    one = SimResult(r.t, {k: v[:, None] for k, v in r.signals.items()}, r.inputs, r.settle_time, r.dt, r.method,
                    r.notes, r.input_period)
    return summarize_batch(one)


def _batch_run(cfg, params, Ts, duration, engine="auto", threads=1, record_every=5):
    """The samples of ``params`` as one batch (the matrices of every sample's own model)."""
    n = len(next(iter(params.values())))
    models = [config_model(B._sample_config(cfg, params, i), Ts) for i in range(n)]
    st = settings(cfg)
    mats = [np.stack([getattr(m.plant, k) for m in models]) for k in ("Lx", "Ld", "Lr", "Ax", "Bd", "Br")]
    taus = np.stack([m.plant.delay_seconds(m.delays) for m in models])
    return simulate(models[0], config_input(cfg), config_load(cfg), duration=duration, dt=st["dt"],
                    initial=st["initial"], batch=Batch(n, *mats, taus), record_every=record_every,
                    engine=engine, threads=threads)


def _compare_batch(cfg, spreads, n, duration, Ts=None, seed=4):
    res = B.run_batch(cfg, n, spreads, seed=seed, duration=duration, Ts=Ts, executor=SerialExecutor())
    singles = [_single(cfg, res.parameters, i, Ts, duration) for i in range(n)]
    ref = [_columns(r) for r in singles]
    for k, col in res.columns.items():
        _close(col, np.concatenate([c[k] for c in ref]), f"column {k}")
    return res, singles


@pytest.fixture(scope="module")
def gadi():
    return load_example("gadi2013", sets=["human.d1=0.12", "human.d2=0.1"])


def test_gadi_differing_delays_every_column_and_series(gadi):
    # one full group of lanes and a short group (spare lanes write nothing)
    n, T = B._lanes() + 5, 3.0
    res, singles = _compare_batch(gadi, ["human.K=30%", "human.d1=0.08:0.12"], n, T)
    d1 = res.parameters["human.d1"]
    assert np.unique(d1).size == n  # every sample its own delay (its own ring taps)
    assert any("lane kernel" in s for s in res.summary["notes"])
    assert any("stacked arrays" in s for s in res.summary["notes"])  # the models built together
    assert not any("one at a time" in s for s in res.summary["notes"])
    # the recorded series of the batch kernel, sample by sample, on one and on two threads
    for threads in (1, 2):
        r = _batch_run(gadi, res.parameters, None, T, threads=threads)
        for name in ("y_e", "f_eh", "F_A", "human.theta_h"):
            for i in range(n):
                _close(r.signals[name][:, i], singles[i].signals[name], f"{name} of sample {i} ({threads} thread(s))")


def test_lane_kernel_equals_the_one_sample_kernel_bit_for_bit(gadi):
    params = B.draw_parameters(9, [("human.K", 2.8, 5.2), ("human.d1", 0.08, 0.12), ("human.d2", 0.07, 0.1)], 11, 0, 11)
    a = _batch_run(gadi, params, None, 2.0)
    b = _batch_run(gadi, params, None, 2.0, engine="native-single")
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k


def _variant(tmp_path, name, defines):
    """The simulation kernels compiled on their own with ``defines``, loaded as the native library."""
    import ctypes
    import shutil
    import subprocess
    from pathlib import Path

    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        pytest.skip("no C compiler")
    src = Path(__file__).resolve().parents[1] / "src" / "strongarm" / "sim"
    lib = tmp_path / f"{name}.so"
    subprocess.run([cc, "-std=c99", "-O2", "-ffp-contract=off", "-fno-strict-aliasing", "-Wno-psabi", "-shared",
                    "-fPIC", *defines, f"-I{src}", str(src / "_kernel.c"), str(src / "_lanes.c"), "-o", str(lib),
                    "-lm"], check=True, capture_output=True)
    return ctypes.CDLL(str(lib))


@pytest.mark.parametrize("name, defines", [
    ("portable", ["-DSK_PORTABLE_LANES"]),  # no vector types: the helpers loop over each lane
    ("baseline-isa", ["-DSK_NO_CLONES"]),  # vector types, no AVX2 clone (what a processor without AVX2 runs)
])
def test_every_build_of_the_lane_kernel_equals_the_one_sample_kernel(gadi, tmp_path, monkeypatch, name, defines):
    from strongarm.sim import native

    lib = _variant(tmp_path, name, defines)
    monkeypatch.setattr(native, "library", lambda: lib)
    params = B.draw_parameters(B._lanes() + 3, [("human.K", 2.8, 5.2), ("human.d1", 0.08, 0.12)], 11, 0, 11)
    a = _batch_run(gadi, params, None, 1.0)
    b = _batch_run(gadi, params, None, 1.0, engine="native-single")
    assert a.signals["y_e"].shape[1] == len(params["human.K"])
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), (name, k)


def test_part2_every_column():
    cfg = load_example("kazerooni_part2")
    res, _ = _compare_batch(cfg, ["human.phi=20%", "compensator.Kh=10:20"], 10, 3.0)
    assert any("stacked arrays" in s for s in res.summary["notes"])


@pytest.mark.parametrize("example, spreads, sets", [
    ("gadi2013", [("human.K", 2.8, 5.2), ("human.B", 0.7, 1.1), ("human.d1", 0.08, 0.12)],
     ["human.d1=0.12", "human.d2=0.1"]),
    ("kazerooni_part2", [("human.phi", 1.2, 1.8), ("compensator.Kh", 10.0, 20.0), ("human.I_m1", 150.0, 250.0)], []),
])
def test_stacked_build_equals_each_samples_own_build(example, spreads, sets):
    from strongarm.sim.vbuild import Tee, chunk_plants

    cfg = load_example(example, sets=sets)
    n = 7
    params = B.draw_parameters(5, spreads, n, 0, n)
    job = dict(cfg=cfg, params=params, Ts=None)
    tee = Tee()
    first = config_model(B._sample_config(cfg, params, 0), None, assembler=tee)
    models, why = chunk_plants(job, first, 0, n, B._sample_config, tee.calls)
    assert why is None
    for i, m in enumerate(models):
        own = config_model(B._sample_config(cfg, params, i), None).plant
        assert m.plant.signals == own.signals and m.plant.delayed == own.delayed and m.plant.inputs == own.inputs
        for k in ("Lx", "Ld", "Lr", "Ax", "Bd", "Br"):
            assert np.array_equal(getattr(m.plant, k), getattr(own, k)), (i, k)
        assert np.array_equal(m.plant.delay_seconds(m.delays), own.delay_seconds(dict(own_delays(cfg, params, i))))


def own_delays(cfg, params, i):
    return config_model(B._sample_config(cfg, params, i), None).delays


def test_part2_sampled_controller_delay_free_batch():
    # a sampled controller whose gains do not move: the samples share the loop (lane kernel)
    cfg = load_example("kazerooni_part2")
    res, _ = _compare_batch(cfg, ["human.gamma=20%"], 9, 2.0, Ts=0.002)
    assert not any("one at a time" in s for s in res.summary["notes"])
    # the cut-out controller: the models are built one by one (labelled), the kernel still shared
    assert any("built on its own (the controller is cut out" in s for s in res.summary["notes"])


def test_spread_controller_gain_of_a_sampled_controller_falls_back(gadi):
    # Ts cuts the controller out of the plant: K_A is then no plant matrix, and one chunk's samples
    # cannot share a controller; each must run with its own (the old code ran them all with the
    # first sample's K_A: identical F_A peaks)
    res, singles = _compare_batch(gadi, ["controller.KA=100:150"], 6, 2.0, Ts=0.002)
    peaks = res.columns["F_A_peak"]
    assert np.unique(peaks).size == 6
    assert any("one at a time" in s and "controller" in s for s in res.summary["notes"])


def test_spread_of_the_time_grid_is_refused(gadi):
    from strongarm.errors import ConfigError

    with pytest.raises(ConfigError, match="one time grid"):
        B.run_batch(gadi, 4, ["simulation.dt=0.0005:0.001"], duration=1.0, executor=SerialExecutor())


def _elbow(tmp_path, environment, extra=""):
    from elbow import elbow_toml

    from strongarm.config import load_config

    path = tmp_path / "elbow.toml"
    path.write_text(elbow_toml(environment=environment, simulation="""
[simulation]
duration = 2.0
dt = 0.0005
input = { kind = "smooth", to = 0.3, t0 = 0.2, t1 = 0.8 }
""" + extra))
    return load_config(path)


@pytest.mark.parametrize("environment, kind", [
    ('type = "lifted_mass"\nm = 2.0\nl = 0.3\ny0 = 0.0', "gravity"),
    ('type = "contact"\nC = 20.0\nK = 500.0\ny_c = 0.002', "contact"),
])
def test_nonlinear_loads_with_differing_delays(tmp_path, environment, kind):
    # the nonlinear load runs in the lane kernel too (per lane); the models are built one by one
    cfg = _elbow(tmp_path, environment)
    assert config_model(cfg, None).nonlinear["kind"] == kind
    res, singles = _compare_batch(cfg, ["human.K=30%", "human.d1=0.02:0.04", "human.d2=0.02:0.04"], 10, 2.0)
    assert any("lane kernel" in s for s in res.summary["notes"])
    assert any("built on its own (a nonlinear load)" in s for s in res.summary["notes"])
    r = _batch_run(cfg, res.parameters, None, 2.0)
    for i in range(10):
        _close(r.signals["f_en"][:, i], singles[i].signals["f_en"], f"f_en of sample {i}")


def test_command_limits_continuous_controller(tmp_path):
    # a continuous controller cut out by command limits (the algebraic loop through the limiter
    # per lane), with delays differing per sample: lanes equal the one-sample kernel bit for bit
    cfg = _elbow(tmp_path, 'type = "lifted_mass"\nm = 2.0\nl = 0.3\ny0 = 0.0',
                 "limits = { command_max = 3.0, rate_max = 20.0 }\n")
    m = config_model(cfg, None)
    assert m.controller is not None and m.digital is None and m.limits.active
    params = B.draw_parameters(2, [("human.K", 7.0, 13.0), ("human.d1", 0.02, 0.04)], 9, 0, 9)
    a = _batch_run(cfg, params, None, 2.0)
    b = _batch_run(cfg, params, None, 2.0, engine="native-single")
    u = a.signals["u_e"]
    assert np.nanmax(u) <= 3.0 + 1e-12 and 0.05 < np.mean(u >= 3.0 - 1e-12) < 0.9  # the limit acts part of the time
    for k in a.signals:
        assert np.array_equal(a.signals[k], b.signals[k], equal_nan=True), k
    _compare_batch(cfg, ["human.K=30%", "human.d1=0.02:0.04"], 9, 2.0)
