"""The small-gain sufficient condition for stability (Part I eqs 32-36, Part II ineq. 12).

SISO (Part I ineq. 34)::

    |G_e H1 S_h + G_e H2 E_n| < |1 + S_eh S_h + S_en E_n|      for all w in (0, inf)

MIMO (Part I ineq. 32)::

    sigma_max(G_e H1 S_h + G_e H2 E_n) < sigma_min(I + S_eh S_h + S_en E_n)

The condition is sufficient only.  It rests on two premises that the paper
leaves implicit and :func:`small_gain` checks: the system with ``H1 = H2 = 0``
is stable, and ``H1``, ``H2`` are themselves stable (their poles are
closed-loop poles when the loop is opened).  ``holds`` is true only when the
inequality and both premises hold.

The supremum over frequency of ``ratio = LHS / RHS`` is taken on a grid built
from the system's own dynamics (:mod:`strongarm.analysis._freqgrid`): two decades
beyond the poles and zeros of every block (``H1``, ``H2`` included), of both sides
and of the nominal loop (``H1 = H2 = 0``, whose roots are the zeros of ``R``),
and the scales ``1/tau`` of the delays; 150 points per decade, points around
every resonance, a linear grid resolving the delays' ripple.  It is refined by
bounded scalar maximisation around the largest grid maxima and around every
resonance, together with the exact limits at ``w -> 0`` (Taylor series at
``s = 0``) and ``w -> inf`` (leading terms; with delays, the leading exponential
sums over their period).  Both sides are formed by transfer
function algebra on the blocks, and the exact factors of ``s`` shared by
numerator and denominator (the velocity-controlled extender's integrator
against ``S_h(0) = 0``) are cancelled before evaluation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize_scalar

from ..errors import AnalysisError
from ..lti import TF, TFMatrix
from ..models.compensators import Compensators
from ..system import CoupledSystem, cancel_s
from ._freqgrid import FrequencyGrid, FrequencyResponse, frequency_grid, limit_at_infinity, limit_at_zero, refined_sup
from .exact import IntervalResult, parametric, search_end, stability

__all__ = ["SmallGainResult", "small_gain", "small_gain_interval", "sides", "h1_bound"]


@dataclass(frozen=True)
class SmallGainResult:
    """Both sides of the small-gain inequality over frequency.

    Attributes
    ----------
    holds : bool
        Inequality holds at every frequency and both premises hold.
    inequality_holds : bool
        ``sup_w LHS/RHS < 1``.
    premise_holds : bool
        Nominal loop (``H1 = H2 = 0``) stable and ``H1``, ``H2`` stable.
    worst_ratio : float
        ``sup_w LHS(w)/RHS(w)`` (may be ``inf``).
    worst_frequency_rad_s : float
        Where the supremum is attained (``inf`` when it is the limit at infinity,
        ``0`` at zero frequency).
    omega, lhs, rhs : numpy.ndarray
        The grid and both sides on it (for plots).
    form : str
        ``"siso"`` or ``"mimo"``.
    notes : list of str
    """

    holds: bool
    inequality_holds: bool
    premise_holds: bool
    worst_ratio: float
    worst_frequency_rad_s: float
    omega: np.ndarray
    lhs: np.ndarray
    rhs: np.ndarray
    form: str
    notes: list = field(default_factory=list)


def sides(system: CoupledSystem) -> tuple[TFMatrix, TFMatrix]:
    """``L = G_e H1 S_h + G_e H2 E_n`` and ``R = I + S_eh S_h + S_en E_n`` (Part I eq. 32)."""
    b = system.blocks
    n = system.n
    L = (b["G_e"] @ b["H1"] @ b["S_h"]) + (b["G_e"] @ b["H2"] @ b["E_n"])
    R = TFMatrix.identity(n) + (b["S_eh"] @ b["S_h"]) + (b["S_en"] @ b["E_n"])
    return L, R


def _tail_limit(ratio_fn, w_edge: float, toward: int, period: float | None = None) -> float:
    """``sigma_max(L) / sigma_min(R)`` as ``w -> 0`` (``toward = -1``) or ``w -> inf`` (``+1``),
    from the grid's edge ``w_edge`` outward over 8 decades (MIMO).

    A rational matrix's singular values follow powers of ``w`` there: the ratio is
    called unbounded when it still grows by more than a factor 10^0.25 per decade over
    the last two decades, else its value 8 decades out is the limit.  With delays
    (``period`` = ``2 pi / tau_max``, toward infinity) each far value is the largest over one
    period of the ripple (64 samples).
    """
    ws = w_edge * 10.0 ** (toward * np.array([2.0, 4.0, 6.0, 8.0]))
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        if period is None:
            v = np.asarray(ratio_fn(ws), float)
        else:
            off = np.linspace(0.0, period, 64, endpoint=False)
            v = np.array([np.max(np.asarray(ratio_fn(x + off), float)) for x in ws])
    if not np.all(np.isfinite(v)):
        return math.inf
    if v[-2] > 0 and math.log10(v[-1] / v[-2]) / 2.0 > 0.25:
        return math.inf
    return float(v[-1])


_NOMINAL: dict = {}


def _nominal_stable(system: CoupledSystem) -> tuple[bool, list[str], np.ndarray]:
    """Is the loop with ``H1 = H2 = 0`` stable?  Also its roots (the zeros of ``R``, which the
    frequency grid resolves).  Cached by value: the numerators and denominators of the blocks this
    loop has (``G_e, S_eh, S_en, S_h, E_n``; quasi-polynomials compare and hash by their exact
    coefficients) and the delays.  So a config loaded again with only a compensator value changed
    (the designer's slider) finds the loop it had: 3 ms of a small-gain check's 11."""
    n = system.n
    b = system.blocks
    key = tuple((name, tuple((b[name][i, j].num, b[name][i, j].den) for i in range(n) for j in range(n)))
                for name in ("G_e", "S_eh", "S_en", "S_h", "E_n")) + (tuple(sorted(system.delays.items())),)
    if key in _NOMINAL:
        return _NOMINAL[key]
    zero = Compensators(H1=TFMatrix.zeros(n, n), H2=TFMatrix.zeros(n, n), kind="zero")
    nominal = CoupledSystem(
        system.extender, system.human, system.environment, zero, system.name, dict(system.delays), (), system.load, system.excitation
    )
    notes = []
    roots = np.zeros(0, complex)
    try:
        st = stability(nominal)
        ok = st.stable
        roots = np.asarray(st.poles, complex)
        if not ok:
            notes.append(
                "premise fails: the loop with H1 = H2 = 0 is unstable "
                f"(rightmost root {st.rightmost_root:.4g}), so the small-gain condition proves nothing"
            )
    except Exception as e:  # delays: cannot check here
        ok = False
        notes.append(f"premise not checked ({e}); the condition is not claimed to hold")
    if len(_NOMINAL) > 128:
        _NOMINAL.clear()
    _NOMINAL[key] = (ok, notes, roots)
    return ok, notes, roots


def _premise(system: CoupledSystem) -> tuple[bool, list[str]]:
    ok, notes, _ = _nominal_stable(system)
    notes = list(notes)
    for name in ("H1", "H2"):
        M = system.blocks[name]
        p, q = M.shape
        for i in range(p):
            for j in range(q):
                h = M[i, j]
                if h.is_zero or not h.is_delay_free:
                    continue
                r = h.poles()
                if r.size and np.max(r.real) >= 0:
                    ok = False
                    notes.append(f"premise fails: {name} has a pole at {r[np.argmax(r.real)]:.4g} (not stable)")
    return ok, notes


def _blocks(system: CoupledSystem) -> list[TF]:
    """Every entry of every block (``G_e, S_eh, S_en, S_h, E_n, H1, H2``)."""
    out = []
    for M in system.blocks.values():
        p, q = M.shape
        out.extend(M[i, j] for i in range(p) for j in range(q) if not M[i, j].is_zero)
    return out


def _grid(system: CoupledSystem, tfs) -> FrequencyGrid:
    """The small-gain grid: the dynamics of every block, of the sides, of the nominal loop
    (its roots are the zeros of ``R``) and the delays' scales (:func:`frequency_grid`)."""
    _, _, nominal_roots = _nominal_stable(system)
    return frequency_grid(_blocks(system) + [t for t in tfs if t is not None and not t.is_zero],
                          system.delays, nominal_roots)


def _matrix_response(M: TFMatrix, delays):
    """``w -> M.freqresp(w, delays)`` (shape ``w.shape + M.shape``), each entry a compiled
    :class:`~strongarm.analysis._freqgrid.FrequencyResponse` (the same values)."""
    p, m = M.shape
    entries = [[FrequencyResponse(M[i, j], delays) for j in range(m)] for i in range(p)]

    def at(w):
        w = np.asarray(w, dtype=float)
        out = np.empty(w.shape + (p, m), dtype=complex)
        for i in range(p):
            for j in range(m):
                out[..., i, j] = entries[i][j](w)
        return out
    return at


def small_gain(system: CoupledSystem, omega=None) -> SmallGainResult:
    """Evaluate the small-gain condition of Part I eq. 32 (34 for SISO).

    Parameters
    ----------
    system : CoupledSystem
    omega : array_like, optional
        Frequencies (rad/s) for the returned curves; the supremum is always
        searched on the full automatic grid.
    """
    L, R = sides(system)
    n = system.n
    notes: list[str] = []
    delays = system.delays
    if n == 1:
        q = cancel_s(L[0, 0] / R[0, 0]) if not L[0, 0].is_zero else None
        if q is None:
            ratio_fn = lambda w: np.zeros(np.shape(w))
        else:
            ratio_fn = FrequencyResponse(q, delays).magnitude
        grid = _grid(system, [q, R[0, 0]])
        if q is None:
            limits = (0.0, 0.0)
        else:
            at_inf, inf_notes = limit_at_infinity(q.num, q.den, delays)
            limits = (limit_at_zero(q.num, q.den, delays), at_inf)
            notes += inf_notes
        lhs_fn = FrequencyResponse(L[0, 0], delays).magnitude
        rhs_fn = FrequencyResponse(R[0, 0], delays).magnitude
        form = "siso"
    else:
        Lf, Rf = _matrix_response(L, delays), _matrix_response(R, delays)

        def both(w):
            w = np.atleast_1d(w)
            Lw = Lf(w)
            Rw = Rf(w)
            smax = np.linalg.svd(Lw, compute_uv=False)[..., 0]
            smin = np.linalg.svd(Rw, compute_uv=False)[..., -1]
            return smax, smin

        def ratio_fn(w):
            a, b = both(w)
            return np.where(b > 0, a / np.where(b > 0, b, 1.0), np.inf)

        entries = [L[i, j] for i in range(n) for j in range(n)] + [R[i, j] for i in range(n) for j in range(n)]
        grid = _grid(system, entries)
        taus = [t for e in entries for qq in (e.num, e.den) if qq.names for t in qq.term_delays(delays).values() if t > 0]
        period = 2.0 * math.pi / max(taus) if taus else None
        limits = (_tail_limit(ratio_fn, grid.omega[0], -1), _tail_limit(ratio_fn, grid.omega[-1], +1, period))
        if taus:
            notes.append("MIMO with delays: the w -> inf limit is the largest ratio over one period of the delay "
                         "ripple, sampled at 64 points 2 to 8 decades beyond the grid")
        lhs_fn = lambda w: both(w)[0]
        rhs_fn = lambda w: both(w)[1]
        form = "mimo"
    notes += grid.notes
    if any(v > 0 for v in delays.values()):
        notes.append(f"with delays the supremum is sampled on {grid.omega.size} frequencies from {grid.omega[0]:.3g} to "
                     f"{grid.omega[-1]:.3g} rad/s (including a linear grid resolving the delay ripple) and refined; "
                     "beyond them the ratio is taken to follow its leading terms")
    r = ratio_fn(grid.omega)
    best_r, best_w = refined_sup(ratio_fn, grid, np.asarray(r, float))
    if limits[1] >= best_r and limits[1] > 0:
        best_r, best_w = limits[1], math.inf
    if limits[0] > best_r:
        best_r, best_w = limits[0], 0.0
    ineq = bool(best_r < 1.0)
    premise, pnotes = _premise(system)
    notes = list(dict.fromkeys(notes + pnotes))  # one note per distinct failure
    if math.isinf(best_w) and best_r >= 1:
        notes.append("the inequality fails in the limit w -> inf (the loop gain does not roll off)")
    w_out = grid.omega if omega is None else np.asarray(omega, float)
    return SmallGainResult(
        holds=ineq and premise,
        inequality_holds=ineq,
        premise_holds=premise,
        worst_ratio=float(best_r),
        worst_frequency_rad_s=float(best_w),
        omega=w_out,
        lhs=lhs_fn(w_out),
        rhs=rhs_fn(w_out),
        form=form,
        notes=notes,
    )


def h1_bound(system: CoupledSystem, omega) -> tuple[np.ndarray, np.ndarray]:
    """``|H1(jw)|`` and its bound ``|1 + S_eh S_h + S_en E_n| / |G_e S_h|`` (Part I ineq. 35,
    Part II ineq. 12; SISO with ``H2 = 0``)."""
    if system.n != 1:
        raise AnalysisError("the |H1| bound form is for one degree of freedom", "system")
    b = system.blocks
    if not b["H2"][0, 0].is_zero:
        raise AnalysisError("the |H1| bound form needs H2 = 0; plot both sides of ineq. 34 instead", "compensator.H2")
    _, R = sides(system)
    bound = cancel_s(R[0, 0] / (b["G_e"][0, 0] * b["S_h"][0, 0]))
    w = np.asarray(omega, float)
    return np.abs(b["H1"][0, 0].freqresp(w, system.delays)), np.abs(bound.freqresp(w, system.delays))


def _siso_sides_tf(system: CoupledSystem) -> tuple[TF, TF]:
    L, R = sides(system)
    return L[0, 0], R[0, 0]


def _exact_siso_interval(p0, lo, hi, make):
    """Exact small-gain interval when ``L`` and ``R`` are affine in ``p`` or ``1/p`` (SISO).

    For each frequency, ``q_w(t) = |L0 + t L1|^2 - |R0 + t R1|^2`` is a
    quadratic in ``t`` and the condition holds where ``q_w < 0``; the interval
    around the configured value is bounded by the nearest roots, whose
    extrema over ``w`` are located on the frequency grid and refined by
    bounded scalar optimisation.  Returns ``None`` when the structure does not apply.
    """
    base = make(p0)
    if base.n != 1:
        return None
    transforms = [("identity", lambda t: t, lambda p: p)]
    if p0 != 0 and (lo >= 0 or hi <= 0):
        transforms.append(("reciprocal", lambda t: 1.0 / t, lambda p: 1.0 / p))
    L0tf, R0tf = _siso_sides_tf(base)
    q0 = cancel_s(L0tf / R0tf) if not L0tf.is_zero else None
    grid = _grid(base, [q0, R0tf]).omega
    grid = np.concatenate([grid[:1] * np.logspace(-2, 0, 30)[:-1], grid, grid[-1:] * np.logspace(0, 2, 30)[1:]])
    delays = base.delays
    for name, to_p, to_t in transforms:
        t0 = to_t(p0)
        scale = abs(t0) if t0 != 0 else 1.0
        ts = [t0, t0 + 0.5 * scale, t0 + 1.5 * scale, t0 + 4.0 * scale] if name == "identity" else [t0, 1.5 * t0, 3.0 * t0, 0.6 * t0]
        try:
            syss = [make(to_p(t)) if t != t0 else base for t in ts]
        except Exception:
            continue
        if any(s.extender is not base.extender or s.human is not base.human or s.environment is not base.environment for s in syss):
            continue  # the nominal loop depends on the parameter: use the general search
        sides_ = [_siso_sides_tf(s) for s in syss]

        def ev(w, k):
            Lk, Rk = sides_[k]
            return Lk.freqresp(w, delays), Rk.freqresp(w, delays)

        La, Ra = ev(grid, 0)
        Lb, Rb = ev(grid, 1)
        L1 = (Lb - La) / (ts[1] - ts[0])
        R1 = (Rb - Ra) / (ts[1] - ts[0])
        L0 = La - ts[0] * L1
        R0 = Ra - ts[0] * R1
        ok = True
        for k in (2, 3):
            Lk, Rk = ev(grid, k)
            nl = np.maximum(np.abs(La), np.abs(Lk)) + 1e-300
            nr = np.maximum(np.abs(Ra), np.abs(Rk)) + 1e-300
            if np.max(np.abs(L0 + ts[k] * L1 - Lk) / nl) > 1e-8 or np.max(np.abs(R0 + ts[k] * R1 - Rk) / nr) > 1e-8:
                ok = False
                break
        if not ok:
            continue
        # the premise (stable H1, H2, stable loop without them) must hold at every sample, as it does
        # at the configured value syss[0]: else the parameter moves it and the general search decides
        if not all(_premise(s)[0] for s in syss):
            continue

        def ends_at(Lz, L1z, Rz, R1z):
            A = np.abs(L1z) ** 2 - np.abs(R1z) ** 2
            B = 2.0 * np.real(Lz * np.conj(L1z) - Rz * np.conj(R1z))
            C = np.abs(Lz) ** 2 - np.abs(Rz) ** 2
            up = np.full(np.shape(A), np.inf)
            dn = np.full(np.shape(A), -np.inf)
            disc = B * B - 4 * A * C
            for idx in np.ndindex(np.shape(A)):
                a, b, c = float(A[idx]), float(B[idx]), float(C[idx])
                roots = []
                if abs(a) <= 1e-14 * (abs(b) * scale + abs(c) + 1e-300) / max(scale, 1.0) ** 2:
                    if b != 0:
                        roots = [-c / b]
                elif disc[idx] >= 0:
                    sq = math.sqrt(disc[idx])
                    # numerically stable quadratic roots
                    qq = -0.5 * (b + math.copysign(sq, b))
                    roots = [qq / a] + ([c / qq] if qq != 0 else [])
                for r in roots:
                    if name == "reciprocal" and r * t0 <= 0:
                        continue  # beyond p = +-inf: outside the parameter's domain
                    if r > t0:
                        up[idx] = min(up[idx], r)
                    elif r < t0:
                        dn[idx] = max(dn[idx], r)
            return dn, up

        dn, up = ends_at(L0, L1, R0, R1)

        def at(w):
            La_, Ra_ = ev(np.array([w]), 0)
            Lb_, Rb_ = ev(np.array([w]), 1)
            L1_ = (Lb_ - La_) / (ts[1] - ts[0])
            R1_ = (Rb_ - Ra_) / (ts[1] - ts[0])
            return ends_at(La_ - ts[0] * L1_, L1_, Ra_ - ts[0] * R1_, R1_)

        def refine(values, pick_min):
            i = int(np.argmin(values) if pick_min else np.argmax(values))
            v = float(values[i])
            if not math.isfinite(v):
                return None, None
            wbest = float(grid[i])
            if 0 < i < len(grid) - 1:
                sign = 1.0 if pick_min else -1.0
                f = lambda x: sign * float((at(10.0**x)[1] if pick_min else at(10.0**x)[0])[0])
                res = minimize_scalar(f, bounds=(math.log10(grid[i - 1]), math.log10(grid[i + 1])), method="bounded", options={"xatol": 1e-12})
                cand = sign * float(res.fun)
                if math.isfinite(cand) and ((pick_min and cand < v) or (not pick_min and cand > v)):
                    v, wbest = cand, 10.0 ** float(res.x)
            if i == len(grid) - 1:
                wbest = math.inf
            return v, wbest

        t_hi, w_hi = refine(up, True)
        t_lo, w_lo = refine(dn, False)
        t_ends = [(t_lo, w_lo), (t_hi, w_hi)]
        # map back to the parameter
        out = []
        for tv, wv in t_ends:
            out.append((None, None) if tv is None else (to_p(tv) if tv != 0 else (math.inf if name == "reciprocal" else 0.0), wv))
        if name == "reciprocal":
            out = out[::-1]
        (plo, wlo), (phi, whi) = out
        ends = []
        for pv, wv, dom, side in ((plo, wlo, lo, "lo"), (phi, whi, hi, "hi")):
            if pv is None or (name == "reciprocal" and pv in (math.inf, -math.inf)):
                ends.append((None, None, "unbounded") if math.isinf(dom) else (dom, None, "domain"))
            elif (side == "lo" and pv <= dom) or (side == "hi" and pv >= dom):
                ends.append((dom, None, "domain"))
            else:
                ends.append((float(pv), wv, "crossing"))
        return ends, f"exact: LHS and RHS affine in {'the parameter' if name == 'identity' else 'the reciprocal of the parameter'}; per-frequency quadratic in the parameter, extremes over frequency refined"
    return None


def small_gain_interval(cfg, path: str, max_ratio: float = 1e6, factor: float = 1.25) -> IntervalResult:
    """The interval of ``path`` containing its configured value on which the small-gain
    condition holds, ends found to 1e-6 relative by Brent's method.

    The parameter is stepped outward geometrically (ratio ``factor``) from the
    configured value until the condition fails, then the end is refined; a
    window in which the condition fails narrower than one step could be missed,
    which the result's notes say.
    """
    from ..config import get_path, param_domain

    lo, hi, lo_open = param_domain(cfg, path)
    p0 = float(get_path(cfg.raw, path))
    make = parametric(cfg, path)

    def g(p):
        r = small_gain(make(p))
        return (r.worst_ratio - 1.0) if r.premise_holds else 1.0, r

    g0, r0 = g(p0)
    if g0 >= 0:
        return IntervalResult(
            path, p0, False, None, method="condition fails at the configured value",
            notes=[f"the small-gain condition does not hold at {path} = {p0:g} (sup ratio {r0.worst_ratio:.4g})"] + r0.notes,
        )
    exact = _exact_siso_interval(p0, lo, hi, make)
    if exact is not None:
        ends, method = exact
        return IntervalResult.from_ends(path, p0, ends, lo_open, method, 1e-9, [],
                                        "the condition holds for every value toward the {side} end")

    def next_value(prev, direction, scale):
        if direction > 0:
            return prev * factor if prev > 0 else prev + scale * (factor - 1)
        return prev / factor if prev > 0 and lo >= 0 else prev - scale * (factor - 1)

    ends = [search_end(lambda p: g(p)[0], lambda p: g(p)[1].worst_frequency_rad_s, p0, lo, hi, d, max_ratio,
                       next_value, lo_open=lo_open, rtol=1e-7) for d in (-1, +1)]
    notes = [
        f"ends found by stepping the parameter by x{factor:g} and Brent's method (rtol 1e-7); "
        "a failing window narrower than one step could be missed"
    ]
    return IntervalResult.from_ends(
        path, p0, ends, lo_open, "sup over frequency of LHS/RHS followed in the parameter, Brent refinement",
        1e-7, notes, "the condition holds toward the {side} end as far as searched (x" + f"{max_ratio:g})",
    )
