"""The batch summary's verdicts and frequencies, formed for all samples at once, against the
per-sample path (each sample through :func:`strongarm.sim.summary._verdict` and the frequency of
its own crossings, the code the batch summary ran sample by sample before): equal bit for bit
on spreads that reach every branch (stable, unstable, undecided, command limit hit, NaN/inf,
divergence, settled, forced periodic and not)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from strongarm.sim import summary as S
from strongarm.sim.engine import SimResult


def _per_sample(result, bound_growth=1e-3):
    """The batch summary's verdict columns, one sample at a time (the previous code)."""
    t = result.t
    N = next(iter(result.signals.values())).shape[1]
    per = {k: S.growth(t, result.signals[k], result.settle_time) for k in S.GROWTH_SIGNALS if k in result.signals}
    bounded, rate, freq = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
    branches = []
    for j in range(N):
        sig = {k: v[:, j] for k, v in result.signals.items()}
        rates = {k: (None if np.isnan(per[k][0][j]) else float(per[k][0][j])) for k in per if np.any(sig[k])}
        verdict, r, best, how, _, _ = S._verdict(t, sig, result.settle_time, rates, bound_growth,
                                                 getattr(result, "input_period", None))
        branches.append((how, verdict))
        bounded[j] = np.nan if verdict is None else float(verdict)
        if r is not None:
            rate[j] = r
        if best is not None:
            freq[j] = per[best][1][j]
    return bounded, rate, freq, branches


def _frequencies_each(tcr, start, count, osc, h, freqs):
    """The frequency of each column on its own (the previous loop of ``growth``)."""
    for j in np.flatnonzero(osc):
        gaps = np.diff(tcr[start[j]:start[j] + count[j]])
        if gaps.size < 2:
            continue
        reg = gaps[gaps <= 1.5 * np.median(gaps)]
        hp = float(np.mean(reg))
        if reg.size >= max(2, gaps.size // 2) and np.std(reg) <= S.FREQ_REGULARITY * hp and hp >= 4 * h:
            freqs[j] = np.pi / hp


def _envelope_each(tw, ad, Ls, ok, thr, rates):
    """The envelope fit of each column on its own (the previous loop of ``growth``, one column per group)."""
    for j in np.flatnonzero(ok):
        L = Ls[j]
        nb = tw.size // L
        if nb < 4:
            continue
        env = ad[: nb * L, j].reshape(nb, L).max(axis=1)
        tc = tw[: nb * L].reshape(nb, L).mean(axis=1)
        keep = env > thr[j]
        if np.count_nonzero(keep) < 4:
            continue
        x, y = tc[keep], np.log(env[keep])
        n = float(x.size)
        rates[j] = (n * np.sum(y * x) - np.sum(x) * np.sum(y)) / (n * np.sum(x * x) - np.sum(x) ** 2)


def _result(t, cols, settle, period=None):
    sig = {k: np.ascontiguousarray(np.stack(v, axis=1)) for k, v in cols.items()}
    return SimResult(t, sig, {}, settle, float(t[1] - t[0]), "synthetic", [], period)


def _synthetic(forced=False, seed=3):
    """Columns of every kind: random damped/growing oscillations and the special cases."""
    rng = np.random.default_rng(seed)
    t = np.linspace(0.0, 10.0, 2001)
    cols = {k: [] for k in ("f_eh", "f_en", "v_e", "y_e", "F_A")}

    def add(feh, fen=None, ve=None, ye=None):
        fen = 0.3 * feh if fen is None else fen
        ve = np.gradient(feh, t) if ve is None else ve
        ye = feh + 1.0 if ye is None else ye
        for k, v in zip(cols, (feh, fen, ve, ye, 2.0 * feh)):
            cols[k].append(np.asarray(v, float) * np.ones_like(t))

    for _ in range(60):  # damped and growing oscillations, slow ones (too short a window), aliased ones
        r, w, ph = rng.uniform(-1.2, 0.8), rng.choice([rng.uniform(0.5, 30.0), rng.uniform(300, 700)]), rng.uniform(0, 6)
        add(np.exp(r * t) * np.sin(w * t + ph))
    for r in (-0.05, 0.02, 1e-4, -1e-3, 1e-3):  # |r| x window below K_TC: undecided
        add(np.exp(r * t) * np.sin(4 * t))
    add(np.exp(-0.5 * t) * (np.sin(5 * t) + np.sin(5.7 * t)))  # two modes beating: no frequency
    bad = np.exp(-t) * np.sin(3 * t)
    add(np.where(t > 9, np.nan, bad), ve=bad)  # NaN
    add(bad, ve=np.where(t > 9, np.inf, bad))  # inf
    add(np.zeros_like(t), np.zeros_like(t), np.zeros_like(t))  # nothing moves: settled
    add(np.full_like(t, 2.0), np.full_like(t, -1.0), np.zeros_like(t))  # constants: settled
    add(np.exp(1.2 * t))  # 1000x over the run: divergence
    add(np.exp(0.3 * t) * np.sin(2 * t), np.exp(0.3 * t) * np.sin(2 * t))  # equal rates: the first wins
    add(np.exp(-0.8 * t) * np.sin(6 * t), ve=t * 0.01)  # one signal's rate not estimable
    add(np.exp(0.6 * t) * np.sin(6 * t), ve=t * 0.01)  # ... while another grows
    add(np.sin(2 * np.pi * t))  # periodic steady state (forced), neutral (free)
    add(np.sin(2 * np.pi * t) * (1 + 0.3 * t))  # forced and growing
    add(np.sin(2 * np.pi * t) + 0.05 * np.sin(7.3 * t))  # forced, not periodic
    return _result(t, cols, math.inf if forced else 3.0, 1.0 if forced else None)


def _assert_equal(res):
    b0, r0, f0, branches = _per_sample(res)
    cols = S.summarize_batch(res)
    for k, ref in (("bounded", b0), ("growth_rate_per_s", r0), ("oscillation_frequency_rad_s", f0)):
        assert np.array_equal(cols[k], ref, equal_nan=True), k
    for name, v in res.signals.items():  # the peak of the finite values (the previous formula)
        i = np.argmax(np.abs(np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)), axis=0)
        assert np.array_equal(cols[f"{name}_peak"], v[i, np.arange(v.shape[1])], equal_nan=True), name
    return branches


@pytest.mark.parametrize("forced", [False, True])
def test_verdicts_at_once_equal_each_samples_verdict(forced):
    res = _synthetic(forced)
    branches = _assert_equal(res)
    seen = set(branches)
    if forced:
        assert {("forced", True), ("forced", False), ("forced", None), ("divergence", False),
                ("settled", True)} <= seen
    else:
        assert {("growth", True), ("growth", False), ("growth", None), ("divergence", False),
                ("settled", True)} <= seen
    # the same columns without a period, and with too few samples per quarter
    if forced:
        _assert_equal(SimResult(res.t, res.signals, {}, res.settle_time, res.dt, "synthetic", [], None))
    short = {k: v[:30] for k, v in res.signals.items()}
    _assert_equal(SimResult(res.t[:30], short, {}, res.settle_time, res.dt, "synthetic", [], res.input_period))


def _columns_of_every_kind():
    res = _synthetic()
    rng = np.random.default_rng(0)
    t = res.t
    extra = np.stack([np.exp(rng.uniform(-1, 0.5) * t) * np.sin(rng.uniform(1, 40) * t + rng.uniform(0, 6))
                      + rng.uniform(0, 0.3) * np.sin(rng.uniform(1, 40) * t) for _ in range(200)], axis=1)
    return t, res.settle_time, [res.signals[k] for k in ("f_eh", "v_e")] + [extra]


def test_frequencies_at_once_equal_each_columns(monkeypatch):
    t, settle, sets = _columns_of_every_kind()
    for s in sets:
        rates, freqs = S.growth(t, s, settle)
        monkeypatch.setattr(S, "_frequencies", _frequencies_each)
        rates0, freqs0 = S.growth(t, s, settle)
        monkeypatch.undo()
        assert np.array_equal(rates, rates0, equal_nan=True)
        assert np.array_equal(freqs, freqs0, equal_nan=True)
        assert np.isfinite(freqs).sum() > 10 and np.isnan(freqs).sum() > 0  # both outcomes reached


def test_envelope_fit_at_once_equals_each_columns_fit(monkeypatch):
    """Every column's growth rate as fitted on its own (numpy's sums of its own blocks); the
    sums' order differs (block after block here), so equal to round-off: 1e-12 relative, or
    1e-12 1/s for a rate near 0 (the fit's sums cancel)."""
    t, settle, sets = _columns_of_every_kind()
    for s in sets:
        rates, _ = S.growth(t, s, settle)
        monkeypatch.setattr(S, "_envelope_fit", _envelope_each)
        rates0, _ = S.growth(t, s, settle)
        monkeypatch.undo()
        assert np.array_equal(np.isnan(rates), np.isnan(rates0)) and np.array_equal(np.isinf(rates), np.isinf(rates0))
        f = np.isfinite(rates0)
        assert f.sum() > 50 and np.allclose(rates[f], rates0[f], rtol=1e-12, atol=1e-12)
        # each column's rate is the same alone as in the batch
        for j in range(0, s.shape[1], 7):
            r1, _ = S.growth(t, s[:, j], settle)
            assert (r1 is None and np.isnan(rates[j])) or r1 == rates[j]


def test_real_batches_every_branch(tmp_path):
    """Runs of the Gadi system over a spread that crosses its stability boundary, and of an elbow
    whose command limit is hit: the batch's columns equal the per-sample verdicts."""
    from test_batch_kernel import _batch_run, _elbow

    from strongarm.config import load_example
    from strongarm.sim import batch as B

    gadi = load_example("gadi2013", sets=["human.d1=0.12", "human.d2=0.1"])
    params = B.draw_parameters(1, [("human.K", 1.0, 12.0), ("human.d1", 0.02, 0.3)], 24, 0, 24)
    res = _batch_run(gadi, params, None, 6.0)
    branches = _assert_equal(res)
    assert {v for _, v in branches} == {True, False, None}
    cfg = _elbow(tmp_path, 'type = "lifted_mass"\nm = 2.0\nl = 0.3\ny0 = 0.0',
                 "limits = { command_max = 3.0, rate_max = 20.0 }\n")
    params = B.draw_parameters(2, [("human.K", 7.0, 13.0), ("human.d1", 0.02, 0.04)], 9, 0, 9)
    res = _batch_run(cfg, params, None, 2.0)
    assert np.nanmax(res.signals["u_e"]) >= 3.0 - 1e-12  # the limit is hit
    _assert_equal(res)
