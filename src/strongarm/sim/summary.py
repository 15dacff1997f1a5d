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

How long is long enough.  A growth-based verdict needs the envelope to have
changed by at least ``e^K_TC`` (``K_TC = 3``, about 20x) over the window: the
window must last ``K_TC`` time constants ``1/|r|`` of the estimated rate ``r``;
a shorter run says ``bounded: null`` and why (``bounded_reason``).  A run that
settles to constants (no dynamic signal) or diverges (non-finite, or 1000x
growth) needs no such margin.

Cross-check with the rightmost root (single runs of a linear model: no
nonlinear load, no command limits).  The caller passes the rightmost root of the
simulated loop from the analyses (exact roots without delays, the spectral method
with delays, the sampled-loop eigenvalues for a digital controller); the summary
reports it next to the run's verdict (``cross_check``).  The run *decides* only
when its window lasts ``K_TC`` time constants ``1/|Re s|`` of that root; else
``bounded`` is null with the reason.  A growth estimate more than ``GROWTH_RTOL``
(10 %) from ``Re s`` is flagged in the notes (the fit still sees other modes;
``growth_agrees: false``).  ``verdict`` is the run's verdict where it decides and
agrees with the root, the root's where the run cannot decide, and *not bounded*
where they disagree (flagged in the notes: a disagreement is a defect to report).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["summarize", "growth", "summarize_batch", "Reference", "K_TC", "GROWTH_RTOL"]

#: Time constants (e-folds of the envelope) a window must hold for a growth-based verdict.
K_TC = 3.0
#: Largest relative difference between the run's growth estimate and ``Re`` of the rightmost root
#: for which the run is taken to have seen that root.
GROWTH_RTOL = 0.10


@dataclass(frozen=True)
class Reference:
    """The rightmost root of the simulated loop, from an analysis (1/s, rad/s).

    Attributes
    ----------
    root : complex
    stable : bool
        The analysis' verdict (every root in the open left half-plane).
    method : str
        How the root was found.
    """

    root: complex
    stable: bool
    method: str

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
    A = np.abs(S)
    finite = np.all(np.isfinite(A), axis=0)
    rates, freqs = _growth_cols(t, S, settle, finite, np.max(np.where(finite[None, :], A, 0.0), axis=0))
    if batch:
        return rates, freqs
    r, f = rates[0], freqs[0]
    return (None if np.isnan(r) else float(r)), (None if np.isnan(f) else float(f))


def _growth_cols(t, S, settle, finite, scale_s):
    """:func:`growth` of the columns of ``S`` (``(T, N)``): ``(rates, freqs)`` arrays; ``finite``
    per column, ``scale_s`` the peak ``|s|`` of each finite column (0 for the others)."""
    N = S.shape[1]
    m = _window(t, settle)
    # the window is the times from its start on (t increases): a slice, so views, not copies
    i0 = int(np.argmax(m)) if m.any() else t.size
    m = slice(i0, None)
    tw = t[m]
    rates = np.full(N, np.nan)
    freqs = np.full(N, np.nan)
    if tw.size < 20:
        return rates, freqs
    rates[~finite] = np.inf
    Sf = S if finite.all() else np.where(finite[None, :], S, 0.0)
    dfull = np.gradient(Sf, t, axis=0)
    afull = np.abs(dfull)
    d, ad = dfull[m], afull[m]
    scale_d = np.max(afull, axis=0)
    # a signal whose changes are round-off of its own size is constant
    const = scale_d * (t[-1] - t[0]) <= 1e-10 * scale_s
    floor = 1e-9 * scale_d  # round-off floor, relative to the derivative's scale over the run
    amax = np.max(ad, axis=0)
    dead = finite & (const | (amax <= floor))
    rates[dead] = -np.inf
    ok = finite & ~dead
    # oscillation: sign changes of the derivative above the floor (sub-sample interpolated); a
    # live value is nonzero, so two live neighbours of opposite signs are a sign change
    live = ad > floor[None, :]
    neg = d < 0
    cross = (neg[1:] != neg[:-1]) & live[1:] & live[:-1]
    # the crossing times, column by column in time order (only where the signal crosses)
    ii, jj = np.nonzero(cross)
    order = np.argsort(jj, kind="stable")
    ii, jj = ii[order], jj[order]
    with np.errstate(divide="ignore", invalid="ignore"):
        tcr = tw[ii] - d[ii, jj] * (tw[ii + 1] - tw[ii]) / (d[ii + 1, jj] - d[ii, jj])
    count = np.bincount(jj, minlength=N)
    start = np.concatenate(([0], np.cumsum(count)[:-1]))
    if tcr.size:  # the first and last crossing of each column (of another column where it has none: unused)
        t_first, t_last = tcr[np.minimum(start, tcr.size - 1)], tcr[np.maximum(start + count - 1, 0)]
    else:
        t_first = t_last = np.zeros(N)
    with np.errstate(invalid="ignore"):
        half = np.where(count >= 3, (t_last - t_first) / np.maximum(count - 1, 1), np.nan)
    osc = ok & np.isfinite(half) & (half > 0)
    span = tw[-1] - tw[0]
    h = tw[1] - tw[0]
    # the frequency is reported only for one dominant oscillation the recording resolves: at
    # least 4 samples per half period (else it may be an alias), and evenly spaced crossings
    # (several modes of similar decay beat: their crossings are irregular)
    # (a gap of several half periods is a crossing lost below the round-off floor: not counted)
    _frequencies(tcr, start, count, osc, h, freqs)
    # block length per sample: at least 1.5 periods
    per = np.where(osc, 2 * half, 0.0)
    blk = np.maximum(np.maximum(span / 40.0, 1.5 * per), 5 * h)
    Ls = np.maximum(1, np.round(blk / h).astype(int))
    _envelope_fit(tw, ad, Ls, ok, np.maximum(floor, 1e-12 * amax) * 10.0, rates)
    return rates, freqs


def _frequencies(tcr, start, count, osc, h, freqs) -> None:
    """The oscillation frequency ``pi / mean(half period)`` of the columns ``osc`` into ``freqs``:
    the half periods are the gaps between the column's crossing times ``tcr[start:start + count]``,
    those longer than 1.5 x their median left out (crossings lost below the round-off floor);
    reported when at least half the gaps (and 2) remain, they are even (standard deviation at most
    ``FREQ_REGULARITY`` of the mean) and at least 4 recorded steps ``h`` long.

    All columns at once: the medians from one sort of the columns' gaps (padded with inf), then
    the columns with the same number of kept gaps form one ``(columns, gaps)`` array reduced along
    its rows, so each column's mean and standard deviation are numpy's 1-D ones on its gaps, bit
    for bit (the tests compare with each column on its own)."""
    js = np.flatnonzero(osc & (count >= 3))
    if not js.size:
        return
    ng = count[js] - 1
    G = int(ng.max())
    idx = start[js][:, None] + np.minimum(np.arange(G + 1)[None, :], ng[:, None])
    gaps = np.diff(tcr[idx], axis=1)
    gaps[np.arange(G)[None, :] >= ng[:, None]] = np.inf  # past a column's last gap
    srt = np.sort(gaps, axis=1)
    rows = np.arange(js.size)
    hi = srt[rows, ng // 2]
    # numpy's median: the middle value, or the mean of the two middle ones ((a + b) / 2)
    med = np.where(ng % 2 == 1, hi, (srt[rows, np.maximum(ng // 2 - 1, 0)] + hi) / 2)
    keep = gaps <= 1.5 * med[:, None]
    kept = np.count_nonzero(keep, axis=1)
    enough = kept >= np.maximum(2, ng // 2)
    for r in np.unique(kept[enough]):
        sel = np.flatnonzero(enough & (kept == r))
        reg = gaps[sel][keep[sel]].reshape(sel.size, r)
        hp = np.mean(reg, axis=1)
        ok = (np.std(reg, axis=1) <= FREQ_REGULARITY * hp) & (hp >= 4 * h)
        freqs[js[sel[ok]]] = np.pi / hp[ok]

def _envelope_fit(tw, ad, Ls, ok, thr, rates) -> None:
    """The growth rate of the columns ``ok`` of ``|ds/dt|`` (``ad``, ``(T, N)`` on the window's
    times ``tw``) into ``rates``: the envelope is the maximum over consecutive blocks of ``Ls[j]``
    samples (at least 4 blocks), the blocks above ``thr[j]`` kept (at least 4), and ``log`` of the
    envelope fitted by a straight line in the block's mean time (least squares; its slope, 1/s).

    All columns at once, whatever their block lengths: the block maxima of every column by one
    ``maximum.reduceat`` over the columns laid end to end, and the least-squares sums over a
    ``(blocks, columns)`` array (zeros past a column's last block), accumulated block after block
    (``cumsum``: the same order for every column, alone or in any batch)."""
    T = tw.size
    cols = np.flatnonzero(ok & (T // np.maximum(Ls, 1) >= 4))
    if not cols.size:
        return
    L = Ls[cols]
    nb = T // L
    nbmax = int(nb.max())
    A = np.empty(cols.size * T + 1)  # the columns end to end, and one spare value (a tail's start)
    A[:-1] = ad[:, cols].T.ravel()
    A[-1] = 0.0
    k = np.repeat(np.arange(cols.size), nb + 1)  # each column's block starts, then its tail's start
    b = np.arange(k.size) - np.repeat(np.cumsum(nb + 1) - (nb + 1), nb + 1)
    red = np.maximum.reduceat(A, k * T + b * L[k])
    inside = b < nb[k]
    present = np.arange(nbmax)[:, None] < nb[None, :]  # (blocks, columns)
    env = np.zeros((nbmax, cols.size))
    env.T[present.T] = red[inside]
    tc = np.zeros((nbmax, cols.size))
    for Lu in np.unique(L):
        n = T // Lu
        tc[:n, L == Lu] = tw[: n * Lu].reshape(n, Lu).mean(axis=1)[:, None]
    keep = present & (env > thr[cols][None, :])
    w = keep.astype(float)
    n_k = w.sum(axis=0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ly = np.where(keep, np.log(np.where(keep, env, 1.0)), 0.0)
        sx = np.cumsum(w * tc, axis=0)[-1]
        sy = np.cumsum(ly, axis=0)[-1]
        sxx = np.cumsum(w * tc ** 2, axis=0)[-1]
        sxy = np.cumsum(ly * tc, axis=0)[-1]
        slope = (n_k * sxy - sx * sy) / (n_k * sxx - sx * sx)
    fit = n_k >= 4
    rates[cols[fit]] = slope[fit]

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


def window_span(t: np.ndarray, settle: float) -> float:
    """Length (s) of the window the growth rate is fitted on (after the inputs settle)."""
    tw = t[_window(t, settle)]
    return float(tw[-1] - tw[0]) if tw.size > 1 else 0.0


def _verdict(t, signals, settle, rates, bound_growth, period=None):
    """``(bounded, growth_rate, signal, how, floor, reason)``.

    Constant signals (the weight on a force augmenting device) carry no evidence
    and are ignored.  ``how`` is ``"growth"`` (free response after the inputs
    settle), ``"forced"`` (inputs still active in the last fifth of the run: the
    envelope of the forced response is compared), ``"divergence"`` or ``"settled"``
    (every signal constant).  A growth-based verdict needs ``|r| * window >= K_TC``
    (module docstring); ``reason`` says why ``bounded`` is None.
    """
    finite = all(bool(np.all(np.isfinite(v))) for v in signals.values())
    if not finite:
        return False, None, None, "divergence", math.inf, None
    dynamic = {k: r for k, r in rates.items() if not (r is not None and r == -math.inf)}
    for k in dynamic:
        if _diverges(t, signals[k]):
            return False, None, None, "divergence", math.inf, None
    if not dynamic:
        return True, None, None, "settled", math.inf, None
    forced = math.isfinite(settle) is False or settle > 0.8 * t[-1]
    if forced:
        v, floor = _forced_verdict(t, {k: signals[k] for k in dynamic}, period)
        why = None if v is not None else (
            "the inputs are still changing near the end and are not periodic, and the response does not clearly grow")
        return v, None, None, "forced", floor, why
    known = {k: r for k, r in dynamic.items() if r is not None and math.isfinite(r)}
    span = window_span(t, settle)
    if not known:
        return None, None, None, "growth", math.inf, (
            "too few oscillation periods after the inputs settle to estimate a growth rate")
    best = max(known, key=known.get)
    r = known[best]
    if r >= bound_growth or len(known) == len(dynamic):
        if abs(r) * span >= K_TC:
            return r < bound_growth, r, best, "growth", math.inf, None
        return None, r, best, "growth", math.inf, (
            f"too short: the {span:.3g} s window after the inputs settle holds {abs(r) * span:.2g} time constants "
            f"1/|r| of the estimated growth rate r = {r:.3g} 1/s (the envelope changed by a factor "
            f"{math.exp(r * span):.3g}); {K_TC:g} are needed, a run of about {K_TC / max(abs(r), 1e-300) + t[-1] - span:.3g} s")
    return None, r, best, "growth", math.inf, (
        "the growth rate of some signals could not be estimated (too few oscillation periods after the inputs settle)")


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


def summarize(result, bound_growth: float = 1e-3, reference: Reference | None = None,
              no_reference: str | None = None) -> dict:
    """The JSON summary of one run (``strongarm simulate --json``).

    ``bounded`` is true when every recorded value is finite and the growth rate
    of the force and velocity envelopes is below ``bound_growth`` (1/s) over a
    window long enough to show it (module docstring), null when the run cannot
    decide (``bounded_reason`` says why).  With a ``reference`` (the rightmost root
    of the simulated loop, from an analysis) the verdict is cross-checked
    (``cross_check``, ``verdict``); ``no_reference`` says why there is none.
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
    verdict, rate, best, how, floor, why = _verdict(t, result.signals, result.settle_time, rates, bound_growth,
                                                    getattr(result, "input_period", None))
    out["growth_rate_per_s"] = rate
    out["growth_rate_by_signal"] = {k: (v if v is not None and math.isfinite(v) else None) for k, v in rates.items()}
    out["oscillation_frequency_rad_s"] = freqs.get(best) if best else None
    out["bounded"] = verdict
    out["bounded_reason"] = why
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
        out["notes"].append(f"boundedness is not claimed: {why}; run longer")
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
    _cross_check(out, window_span(t, result.settle_time), how, reference, no_reference)
    return out


def _cross_check(out: dict, span: float, how: str, ref: Reference | None, no_ref: str | None) -> None:
    """The run's verdict against the rightmost root (module docstring); fills ``rightmost_root``,
    ``cross_check``, ``verdict`` and ``verdict_from`` of the summary ``out``."""
    run = out["bounded"]
    if ref is None:
        out["rightmost_root"] = None
        out["cross_check"] = None
        out["verdict"] = run
        out["verdict_from"] = "the run alone" + (f" (not cross-checked: {no_ref})" if no_ref else "")
        if no_ref:
            out["notes"].append(f"the run's verdict is not cross-checked with the rightmost root: {no_ref}")
        return
    sigma = float(ref.root.real)
    out["rightmost_root"] = {"re": sigma, "im": abs(float(ref.root.imag)), "stable": bool(ref.stable),
                             "method": ref.method}
    n_tc = span * abs(sigma)
    long_enough = n_tc >= K_TC
    rate = out["growth_rate_per_s"]
    rel = abs(rate - sigma) / abs(sigma) if rate is not None and math.isfinite(rate) and sigma != 0 else None
    rate_ok = None if rel is None else rel <= GROWTH_RTOL
    tc = 1.0 / abs(sigma) if sigma != 0 else math.inf
    reason = None
    if how == "settled":
        reason = "nothing moves after t = 0 (every signal constant): the run excites no mode and shows nothing about stability"
    elif run is not None and how in ("growth", "forced") and not long_enough:
        reason = (f"too short for the rightmost root {sigma:+.4g}{abs(ref.root.imag):+.4g}j: the {span:.3g} s window "
                  f"after the inputs settle holds {n_tc:.2g} of the {K_TC:g} time constants 1/|Re s| = {tc:.3g} s "
                  f"needed (a run of about {K_TC * tc + out['duration_s'] - span:.3g} s)")
    if reason is not None:
        out["bounded"] = None
        out["bounded_reason"] = reason
        out["notes"].append(f"boundedness is not claimed by the run: {reason}")
    decided = out["bounded"]
    agree = None if (run is None or how == "settled") else (run == bool(ref.stable))
    if decided is None:
        verdict, source = bool(ref.stable), "the rightmost root (the run cannot decide)"
    elif decided == bool(ref.stable):
        verdict, source = decided, "the run and the rightmost root (they agree)"
    else:
        verdict, source = False, "DISAGREEMENT between the run and the rightmost root: not bounded is taken"
    if agree is False:
        out["notes"].append(
            f"DISAGREEMENT: the run says {'bounded' if run else 'not bounded'} but the rightmost root "
            f"{sigma:+.4g}{abs(ref.root.imag):+.4g}j ({ref.method}) says {'stable' if ref.stable else 'unstable'}; "
            "the verdict is 'not bounded'. Check dt (integration error) and whether that mode is excited; please report")
    if rate_ok is False:
        out["notes"].append(
            f"the run's growth estimate {rate:.4g} 1/s is {100 * rel:.0f} % from Re s = {sigma:.4g} 1/s of the rightmost "
            f"root (tolerance {100 * GROWTH_RTOL:g} %): the fit still sees other modes; a longer run converges to the root")
    out["cross_check"] = {
        "run_verdict": run,
        "root_stable": bool(ref.stable),
        "agree": agree,
        "window_s": span,
        "time_constant_s": tc if math.isfinite(tc) else None,
        "time_constants_in_window": n_tc,
        "long_enough": long_enough,
        "growth_rate_run_per_s": rate,
        "growth_rate_root_per_s": sigma,
        "growth_relative_error": rel,
        "growth_agrees": rate_ok,
    }
    out["verdict"] = verdict
    out["verdict_from"] = source


def summarize_batch(result, bound_growth: float = 1e-3) -> dict:
    """Columns of per-sample summaries for a batch (arrays of length N); each sample is
    judged by its run exactly as a single run is before the cross-check with the rightmost
    root (``bounded`` is 1, 0, or NaN when undecided); batches are not cross-checked.  The
    verdicts of all samples are formed at once (:func:`_verdicts`, the logic of :func:`_verdict`
    on columns)."""
    t = result.t
    cols: dict[str, np.ndarray] = {}
    N = next(iter(result.signals.values())).shape[1]
    finite, peak, absv = {}, {}, {}
    for name, v in result.signals.items():
        A = np.abs(v)  # the peak of the finite values (non-finite ones count as 0)
        bad = ~np.isfinite(A)
        finite[name] = ~bad.any(axis=0)
        if not finite[name].all():
            A[bad] = 0.0
        i = np.argmax(A, axis=0)
        absv[name], peak[name] = A, A[i, np.arange(N)]
        cols[f"{name}_peak"] = v[i, np.arange(N)]
        cols[f"{name}_final"] = v[-1]
    per = {}
    for name in GROWTH_SIGNALS:
        if name in result.signals:
            scale = np.where(finite[name], peak[name], 0.0)
            per[name] = _growth_cols(t, result.signals[name], result.settle_time, finite[name], scale)
    bounded, rate, freq = _verdicts(t, result.signals, result.settle_time, per, bound_growth,
                                    getattr(result, "input_period", None), (finite, peak, absv))
    cols["growth_rate_per_s"] = rate
    cols["oscillation_frequency_rad_s"] = freq
    cols["bounded"] = bounded
    if "f_eh" in result.signals and "f_en" in result.signals:
        cols["steady_ratio_f_en_f_eh"] = _steady_ratio(t, result.signals["f_eh"], result.signals["f_en"])
    return cols


def _verdicts(t, signals, settle, per, bound_growth, period=None, known=None):
    """:func:`_verdict` of every sample of a batch at once: ``(bounded, rate, freq)`` arrays
    (``bounded`` 1, 0 or NaN when undecided; ``rate`` and ``freq`` NaN where :func:`_verdict`
    gives None).  ``signals``: name -> ``(T, N)``; ``per``: growth signal -> ``(rates, freqs)``
    of :func:`growth` (NaN where undetermined).

    The branches are :func:`_verdict`'s, in its order, each on a mask of the samples still
    undecided: non-finite values, divergence (1000x) of a dynamic signal, every signal settled,
    the forced response (the inputs still changing near the end), then the growth rate of the
    fastest-growing signal (the first in ``GROWTH_SIGNALS`` order among equals), decided where
    the window holds ``K_TC`` time constants.  A dynamic signal is one that is not identically
    zero and whose rate is not ``-inf``.  ``known``: ``(finite, peak, absv)`` of each signal
    if already computed (finite columns, peak ``|s|`` with non-finite values as 0, ``|s|`` so)."""
    N = next(iter(signals.values())).shape[1]
    bounded, rate, freq = np.full(N, np.nan), np.full(N, np.nan), np.full(N, np.nan)
    if known is None:
        known = ({}, {}, {})
        for k, v in signals.items():
            A = np.abs(v)
            bad = ~np.isfinite(A)
            known[0][k] = ~bad.any(axis=0)
            A[bad] = 0.0
            known[1][k], known[2][k] = np.max(A, axis=0), A
    fin, peak, absv = known
    todo = np.ones(N, bool)
    for k in signals:
        todo &= fin[k]
    bounded[~todo] = 0.0  # divergence: non-finite values
    names = list(per)
    R = {k: per[k][0] for k in names}
    # (np.any(v) of a finite column: its peak |v| > 0; non-finite columns are decided above)
    dyn = {k: (peak[k] > 0) & ~(R[k] == -math.inf) for k in names}
    n_dyn = np.zeros(N, int)
    div = np.zeros(N, bool)
    for k in names:
        n_dyn += dyn[k]
        div |= dyn[k] & _diverges_cols(t, absv[k])
    bounded[todo & div] = 0.0
    todo &= ~div
    settled = todo & (n_dyn == 0)
    bounded[settled] = 1.0
    todo &= ~settled
    if not math.isfinite(settle) or settle > 0.8 * t[-1]:
        bounded[todo] = _forced_cols(t, {k: signals[k] for k in names}, dyn, period)[todo]
        return bounded, rate, freq
    n_known = np.zeros(N, int)
    best, r = np.full(N, -1), np.full(N, -math.inf)
    for i, k in enumerate(names):
        known = dyn[k] & np.isfinite(R[k])
        n_known += known
        better = known & ((best < 0) | (R[k] > r))  # strictly greater: the first of equals stays (max())
        best[better] = i
        r[better] = R[k][better]
    has = todo & (n_known > 0)  # else undecided: no growth rate could be estimated
    span = window_span(t, settle)
    decide = has & ((r >= bound_growth) | (n_known == n_dyn)) & (np.abs(r) * span >= K_TC)
    bounded[decide] = (r[decide] < bound_growth).astype(float)
    rate[has] = r[has]
    for i, k in enumerate(names):
        m = has & (best == i)
        freq[m] = per[k][1][m]
    return bounded, rate, freq


def _diverges_cols(t, A) -> np.ndarray:
    """:func:`_diverges` of every column of ``|v|`` (``A``, ``(T, N)``)."""
    n = len(t)
    q = max(1, n // 4)
    a = np.max(A[: n - q], axis=0) if n - q > 0 else np.zeros(A.shape[1])
    b = np.max(A[n - q :], axis=0)
    return (a > 0) & (b > 1e3 * a)


def _forced_cols(t, signals, dyn, period) -> np.ndarray:
    """:func:`_forced_verdict` of every column (1, 0 or NaN): ``signals`` name -> ``(T, N)``, of
    which each sample judges those where ``dyn[name]`` (its dynamic signals)."""
    N = next(iter(signals.values())).shape[1]
    out = np.full(N, np.nan)
    n = len(t)
    q = n // 4
    if q < 10:
        return out
    grows = np.zeros(N, bool)
    for k, v in signals.items():
        a = np.max(np.abs(v[n - 2 * q : n - q]), axis=0)
        b = np.max(np.abs(v[n - q :]), axis=0)
        grows |= dyn[k] & (a > 0) & (b >= 1.5 * a)
    out[grows] = 0.0
    if period is None or t[-1] < 3 * period:
        return out
    h = t[1] - t[0]
    m = int(round(period / h))
    if m < 4 or 2 * m >= n:
        return out
    differs = np.zeros(N, bool)
    for k, v in signals.items():
        scale = np.max(np.abs(v[n - 2 * m :]), axis=0)
        differs |= dyn[k] & (scale > 0) & (np.max(np.abs(v[n - m :] - v[n - 2 * m : n - m]), axis=0) > 1e-3 * scale)
    out[~grows & ~differs] = 1.0
    return out
