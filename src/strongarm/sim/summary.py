"""Summaries of simulated runs: peaks, finals, boundedness, growth rate, force ratio.

Growth rate: after the inputs have settled (or over the last 80 % of the run
when they never do), the envelope of ``|ds/dt|`` of each force and velocity
signal is taken as the maximum over consecutive blocks (each block at least
1.5 oscillation periods long), blocks
dropped (below ``1e-8`` of the derivative's scale over the whole run: the
round-off floor), and ``log(envelope)`` is fitted by a straight line
in time: its slope is the growth rate (1/s).  The derivative is used rather
than the signal so that no equilibrium has to be known (a constant offset or a
position that settles anywhere does not bias the estimate).  The oscillation
frequency is ``pi`` over the mean spacing of the sign changes of ``ds/dt``
in the same window (spacings of more than 1.5 times the median are crossings
lost below the round-off floor and are left out), reported only when the
spacings are even (within 15 %: one mode dominates) and at least 4 recorded
samples apart (no alias).  For a linear
system whose rightmost pair dominates, the estimates converge to its real and
imaginary parts (tests check 2 % agreement).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["summarize", "growth", "summarize_batch"]

GROWTH_SIGNALS = ("f_eh", "f_en", "v_e")
#: Largest spread (standard deviation over mean) of the spacings of the derivative's sign
#: changes for which an oscillation frequency is reported.
FREQ_REGULARITY = 0.15


def _window(t: np.ndarray, settle: float) -> np.ndarray:
    T = t[-1]
    start = settle if math.isfinite(settle) and settle < 0.8 * T else 0.2 * T
    start = max(start, t[0])
    return t >= start


def growth(t: np.ndarray, s: np.ndarray, settle: float) -> tuple[float | None, float | None]:
    """``(growth_rate_per_s, frequency_rad_s)`` of a signal; ``None`` when undetermined.

    ``s`` may have a trailing batch dimension (shape ``(T, N)``); the result is
    then a pair of arrays (NaN where undetermined), each sample estimated exactly
    as it would be alone.
    """
    s = np.asarray(s, float)
    batch = s.ndim == 2
    S = s if batch else s[:, None]
    N = S.shape[1]
    m = _window(t, settle)
    tw = t[m]
    rates = np.full(N, np.nan)
    freqs = np.full(N, np.nan)
    if tw.size < 20:
        return (None, None) if not batch else (rates, freqs)
    finite = np.all(np.isfinite(S), axis=0)
    rates[~finite] = np.inf
    Sf = np.where(finite[None, :], S, 0.0)
    dfull = np.gradient(Sf, t, axis=0)
    d = dfull[m]
    scale_d = np.max(np.abs(dfull), axis=0)
    scale_s = np.max(np.abs(Sf), axis=0)
    # a signal whose changes are round-off of its own size is constant
    const = scale_d * (t[-1] - t[0]) <= 1e-10 * scale_s
    floor = 1e-9 * scale_d  # round-off floor, relative to the derivative's scale over the run
    amax = np.max(np.abs(d), axis=0)
    dead = finite & (const | (amax <= floor))
    rates[dead] = -np.inf
    ok = finite & ~dead
    # oscillation: sign changes of the derivative above the floor (sub-sample interpolated)
    live = np.abs(d) > floor[None, :]
    sg = np.sign(d)
    cross = (sg[1:] * sg[:-1] < 0) & live[1:] & live[:-1]
    with np.errstate(divide="ignore", invalid="ignore"):
        tcr = tw[:-1, None] - d[:-1] * (tw[1:, None] - tw[:-1, None]) / (d[1:] - d[:-1])
    count = np.count_nonzero(cross, axis=0)
    first = np.where(cross.any(axis=0), np.argmax(cross, axis=0), 0)
    last = np.where(cross.any(axis=0), cross.shape[0] - 1 - np.argmax(cross[::-1], axis=0), 0)
    cols = np.arange(N)
    with np.errstate(invalid="ignore"):  # inf - inf only in columns with no crossing, which np.where drops
        half = np.where(count >= 3, (tcr[last, cols] - tcr[first, cols]) / np.maximum(count - 1, 1), np.nan)
    osc = ok & np.isfinite(half) & (half > 0)
    span = tw[-1] - tw[0]
    h = tw[1] - tw[0]
    # the frequency is reported only for one dominant oscillation the recording resolves: at
    # least 4 samples per half period (else it may be an alias), and evenly spaced crossings
    # (several modes of similar decay beat: their crossings are irregular)
    # (a gap of several half periods is a crossing lost below the round-off floor: not counted)
    for j in np.flatnonzero(osc):
        gaps = np.diff(tcr[cross[:, j], j])
        if gaps.size < 2:
            continue
        reg = gaps[gaps <= 1.5 * np.median(gaps)]
        hp = float(np.mean(reg))
        if reg.size >= max(2, gaps.size // 2) and np.std(reg) <= FREQ_REGULARITY * hp and hp >= 4 * h:
            freqs[j] = np.pi / hp
    # block length per sample: at least 1.5 periods (samples with equal lengths are done together)
    per = np.where(osc, 2 * half, 0.0)
    blk = np.maximum(np.maximum(span / 40.0, 1.5 * per), 5 * h)
    Ls = np.maximum(1, np.round(blk / h).astype(int))
    for L in np.unique(Ls[ok]):
        sel = np.flatnonzero(ok & (Ls == L))
        nb = tw.size // L
        if nb < 4:
            continue
        env = np.abs(d[: nb * L, sel]).reshape(nb, L, sel.size).max(axis=1)
        tc = tw[: nb * L].reshape(nb, L).mean(axis=1)
        keep = env > (np.maximum(floor[sel], 1e-12 * amax[sel]) * 10.0)[None, :]
        w = keep.astype(float)
        n_k = w.sum(axis=0)
        with np.errstate(divide="ignore", invalid="ignore"):
            ly = np.where(keep, np.log(np.where(keep, env, 1.0)), 0.0)
            sx = (w * tc[:, None]).sum(axis=0)
            sy = ly.sum(axis=0)
            sxx = (w * tc[:, None] ** 2).sum(axis=0)
            sxy = (ly * tc[:, None]).sum(axis=0)
            slope = (n_k * sxy - sx * sy) / (n_k * sxx - sx * sx)
        fit = n_k >= 4
        rates[sel[fit]] = slope[fit]
    if batch:
        return rates, freqs
    r, f = rates[0], freqs[0]
    return (None if np.isnan(r) else float(r)), (None if np.isnan(f) else float(f))


def _oscillates(t, v, settle) -> bool:
    """The derivative of ``v`` changes sign at least three times after the inputs settle."""
    m = _window(t, settle)
    d = np.gradient(np.asarray(v, float), t)[m]
    floor = 1e-9 * max(float(np.max(np.abs(d))) if d.size else 0.0, 1e-300)
    sg = np.sign(np.where(np.abs(d) > floor, d, 0.0))
    return int(np.count_nonzero(sg[1:] * sg[:-1] < 0)) >= 3


def _diverges(t, v) -> bool:
    """The last quarter's peak exceeds 1000 x the peak before it."""
    n = len(t)
    q = max(1, n // 4)
    a = float(np.max(np.abs(v[: n - q]))) if n - q > 0 else 0.0
    b = float(np.max(np.abs(v[n - q :])))
    return a > 0 and b > 1e3 * a


def _verdict(t, signals, settle, rates, bound_growth, period=None):
    """``(bounded, growth_rate, signal, how, floor)``.

    Constant signals (the weight on a force augmenting device) carry no evidence
    and are ignored.  ``how`` is ``"growth"`` (free response after the inputs
    settle), ``"forced"`` (inputs still active in the last fifth of the run: the
    envelope of the forced response is compared), or ``"divergence"``.
    """
    finite = all(bool(np.all(np.isfinite(v))) for v in signals.values())
    if not finite:
        return False, None, None, "growth", math.inf
    dynamic = {k: r for k, r in rates.items() if not (r is not None and r == -math.inf)}
    for k in dynamic:
        if _diverges(t, signals[k]):
            return False, None, None, "divergence", math.inf
    if not dynamic:
        return True, None, None, "growth", math.inf
    forced = math.isfinite(settle) is False or settle > 0.8 * t[-1]
    if forced:
        v, floor = _forced_verdict(t, {k: signals[k] for k in dynamic}, period)
        return v, None, None, "forced", floor
    known = {k: r for k, r in dynamic.items() if r is not None and math.isfinite(r)}
    if any(r >= bound_growth for r in known.values()):
        best = max(known, key=known.get)
        return False, known[best], best, "growth", math.inf
    if len(known) == len(dynamic):
        best = max(known, key=known.get)
        return True, known[best], best, "growth", math.inf
    best = max(known, key=known.get) if known else None
    return None, (known[best] if best else None), best, "growth", math.inf


def _forced_verdict(t, signals, period) -> tuple[bool | None, float]:
    """Runs whose inputs are still changing at the end.

    False when a signal's peak over the last quarter is at least 1.5 x its peak over the
    quarter before.  With periodic forcing (period ``P``, at least three periods in the
    run), True when the last period of every signal repeats the one before to within
    1e-3 of its peak (a periodic steady state).  Otherwise undecided (None).
    """
    n = len(t)
    q = n // 4
    if q < 10:
        return None, math.inf
    for v in signals.values():
        a = float(np.max(np.abs(v[n - 2 * q : n - q])))
        b = float(np.max(np.abs(v[n - q :])))
        if a > 0 and b >= 1.5 * a:
            return False, math.log(1.05) / (t[-1] - t[n - q])
    if period is None or t[-1] < 3 * period:
        return None, math.inf
    h = t[1] - t[0]
    m = int(round(period / h))
    if m < 4 or 2 * m >= n:
        return None, math.inf
    for v in signals.values():
        last, prev = v[n - m :], v[n - 2 * m : n - m]
        scale = float(np.max(np.abs(v[n - 2 * m :])))
        if scale > 0 and float(np.max(np.abs(last - prev))) > 1e-3 * scale:
            return None, math.inf
    return True, math.log(1.0 + 1e-3) / period


def _steady_ratio(t, feh, fen):
    """``|f_en / f_eh|`` over the last 5 % of the run, per sample (NaN where it means nothing).

    Only a force the person still exerts gives a ratio: where the final ``f_eh`` is below
    1e-3 of its peak (both tails decaying, or ``f_eh`` identically 0), or the ratio is not
    finite, the result is NaN.
    """
    feh, fen = np.asarray(feh, float), np.asarray(fen, float)
    tail = t >= t[-1] - max(0.05 * t[-1], 10 * (t[1] - t[0]))
    a = np.mean(fen[tail], axis=0)
    b = np.mean(feh[tail], axis=0)
    peak = np.max(np.abs(np.nan_to_num(feh)), axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        r = np.abs(a / b)
    tiny = (peak == 0) | (np.abs(feh[-1]) < 1e-3 * peak)
    return np.where(tiny | ~np.isfinite(r), np.nan, r)


def summarize(result, bound_growth: float = 1e-3) -> dict:
    """The JSON summary of one run (``strongarm simulate --json``).

    ``bounded`` is true when every recorded value is finite and the growth rate
    of the force and velocity envelopes is below ``bound_growth`` (1/s).
    """
    t = result.t
    out = {"duration_s": float(t[-1]), "dt_s": result.dt, "method": result.method, "signals": {}}
    finite = True
    for name, v in result.signals.items():
        v = np.asarray(v)
        ok = bool(np.all(np.isfinite(v)))
        finite &= ok
        if ok:
            i = int(np.argmax(np.abs(v)))
            out["signals"][name] = {"peak": float(v[i]), "peak_time_s": float(t[i]), "final": float(v[-1])}
        else:
            out["signals"][name] = {"peak": None, "peak_time_s": None, "final": None}
    rates, freqs = {}, {}
    for name in GROWTH_SIGNALS:
        if name in result.signals and np.any(result.signals[name]):
            r, f = growth(t, result.signals[name], result.settle_time)
            rates[name], freqs[name] = r, f
    verdict, rate, best, how, floor = _verdict(t, result.signals, result.settle_time, rates, bound_growth,
                                               getattr(result, "input_period", None))
    out["growth_rate_per_s"] = rate
    out["growth_rate_by_signal"] = {k: (v if v is not None and math.isfinite(v) else None) for k, v in rates.items()}
    out["oscillation_frequency_rad_s"] = freqs.get(best) if best else None
    out["bounded"] = verdict
    out["notes"] = []
    if not finite:
        out["notes"].append("the run diverged (non-finite values)")
    elif how == "forced":
        if verdict is None:
            out["notes"].append(
                "the inputs are still changing near the end and are not periodic: boundedness is decided only "
                "when the response clearly grows; let the inputs settle (or run longer) for a verdict"
            )
        else:
            out["notes"].append(
                "periodic forcing: boundedness judged by comparing the last input period of the response with "
                f"the one before (a periodic steady state within 1e-3); growth slower than {floor:.2g} 1/s "
                "would go unnoticed in this run"
            )
    elif how == "divergence":
        out["notes"].append("the response grows by more than 1000x over the run: not bounded")
    elif verdict is None:
        out["notes"].append(
            "boundedness could not be decided (too few oscillation periods after the inputs settle): run "
            "longer; it is not claimed"
        )
    if rate is not None and math.isfinite(rate) and best and freqs.get(best) is None and _oscillates(
            t, result.signals[best], result.settle_time):
        out["notes"].append(
            "no oscillation frequency is reported: the response has no single dominant oscillation that the "
            "recording resolves (several modes of similar decay, or fewer than 4 samples per half period)"
        )
    if "f_eh" in result.signals and "f_en" in result.signals and finite:
        r = float(_steady_ratio(t, result.signals["f_eh"], result.signals["f_en"]))
        out["steady_ratio_f_en_f_eh"] = None if math.isnan(r) else r
    out["settle_time_s"] = result.settle_time if math.isfinite(result.settle_time) else None
    return out


def summarize_batch(result, bound_growth: float = 1e-3) -> dict:
    """Columns of per-sample summaries for a batch (arrays of length N); each sample is
    judged exactly as a single run would be (``bounded`` is 1, 0, or NaN when undecided)."""
    t = result.t
    cols: dict[str, np.ndarray] = {}
    N = next(iter(result.signals.values())).shape[1]
    for name, v in result.signals.items():
        with np.errstate(invalid="ignore"):
            i = np.argmax(np.abs(np.nan_to_num(v, nan=0.0, posinf=0.0, neginf=0.0)), axis=0)
        cols[f"{name}_peak"] = v[i, np.arange(N)]
        cols[f"{name}_final"] = v[-1]
    per = {}
    for name in GROWTH_SIGNALS:
        if name in result.signals:
            per[name] = growth(t, result.signals[name], result.settle_time)
    bounded = np.full(N, np.nan)
    rate = np.full(N, np.nan)
    freq = np.full(N, np.nan)
    for j in range(N):
        sig = {k: v[:, j] for k, v in result.signals.items()}
        rates = {k: (None if np.isnan(per[k][0][j]) else float(per[k][0][j])) for k in per if np.any(sig[k])}
        verdict, r, best, _, _ = _verdict(t, sig, result.settle_time, rates, bound_growth,
                                          getattr(result, "input_period", None))
        bounded[j] = np.nan if verdict is None else float(verdict)
        if r is not None:
            rate[j] = r
        if best is not None:
            freq[j] = per[best][1][j]
    cols["growth_rate_per_s"] = rate
    cols["oscillation_frequency_rad_s"] = freq
    cols["bounded"] = bounded
    if "f_eh" in result.signals and "f_en" in result.signals:
        cols["steady_ratio_f_en_f_eh"] = _steady_ratio(t, result.signals["f_eh"], result.signals["f_en"])
    return cols
