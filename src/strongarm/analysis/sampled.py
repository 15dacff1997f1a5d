"""What the controller's sample rate does to stability (the digital implementation).

The plant (extender, person, environment, with the primary loop) is
discretised exactly for a zero-order-held command: ``x[k+1] = Phi x[k] +
Gamma u[k]`` with ``[Phi Gamma] = expm([A B; 0 0] Ts)``; the controller is the
same discretisation the simulator and the C runtime use
(:func:`strongarm.sim.digital.discretize`); an optional one-sample
computation delay adds the held previous command as a state.  The discrete
closed loop's eigenvalues ``z`` are reported as equivalent continuous roots
``s = log(z) / Ts`` next to the continuous closed loop's roots, together with
the stable range of a factor on the command (lower and upper gain margins,
:mod:`strongarm.analysis.gain_range`).

Each sample measures before its command is applied (as the simulator and the C
runtime do): a measured signal that responds instantly to the command (the
arm's inertia on a velocity-controlled extender's acceleration, ``S_h = I s^2 +
...``) sees the command held from the previous sample, ``m[k] = Cm x[k] + Dm
u[k-1]``, so the sampled loop has no algebraic loop whatever the controller's
feed-through (it adds the held command as a state).  The continuous loop
with the command scaled by ``k`` does have one, ``u = k (cC xc + cD (Cm x + Dm
u))``; it is solved, ``u = k (...) / (1 - k cD Dm)``, and is ill-posed only at
``k cD Dm = 1`` (counted as unstable).

A plant with reflex delays is lifted over one sample period
(:mod:`strongarm.analysis.sampled_delay`: a delay line of sub-steps, the
fractional part of each delay interpolated, the plant integrated exactly over
each sub-step for a history linear in between; accuracy stated from the
result at two sub-steps).  A position integrator that no force sees
(``z = 1`` exactly, the continuous analysis' hidden integrator) is removed and
reported, as in the continuous analysis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import expm, matrix_balance

from ..errors import AnalysisError
from .gain_range import factor_range

__all__ = ["SampledResult", "sampled_stability"]


@dataclass(frozen=True)
class SampledResult:
    """Stability of the sampled-data loop.

    Attributes
    ----------
    Ts : float
        Sample time, s.
    method : str
    computation_delay : bool
    stable : bool
    spectral_radius : float
        Largest ``|z|`` (hidden integrators removed).
    rightmost_root : complex
        ``log(z)/Ts`` of the eigenvalue with the largest ``|z|``, 1/s.
    continuous_rightmost_root : complex
    gain_margin : float or None
        Upper gain margin: the factor above 1 on the command at which the stable sampled loop
        turns unstable (``None``: stable up to the search bound, or unstable at 1).
    continuous_gain_margin : float or None
        The same for the continuous loop (``None`` also when not computed: delays).
    gain_margin_lower : float or None
        Lower gain margin: the factor below 1 under which the stable sampled loop turns unstable
        (``0.0``: stable down to a zero command; ``None``: unstable at 1).
    continuous_gain_margin_lower : float or None
    stable_factors : tuple of (float, float or None)
        Every interval of the factor on which the sampled loop is stable (upper end ``None``:
        stable up to the search bound), within the searched range.
    continuous_stable_factors : tuple or None
        The same for the continuous loop (``None``: not computed).
    spectral_radius_error : float
        Estimated error of ``spectral_radius`` (0 for a delay-free plant, exact up to round-off;
        with delays the change from half the sub-steps).
    factor_search_max, continuous_factor_search_max : float or None
        Largest factor the stable range was decided at (the search bound, or where round-off
        stopped it).
    notes : list of str
    """

    Ts: float
    method: str
    computation_delay: bool
    stable: bool
    spectral_radius: float
    rightmost_root: complex
    continuous_rightmost_root: complex
    gain_margin: float | None
    continuous_gain_margin: float | None
    gain_margin_lower: float | None = None
    continuous_gain_margin_lower: float | None = None
    stable_factors: tuple = ()
    continuous_stable_factors: tuple | None = None
    spectral_radius_error: float = 0.0
    factor_search_max: float | None = None
    continuous_factor_search_max: float | None = None
    notes: list = field(default_factory=list)


def _feedthrough(P, ui: int, meas: list) -> np.ndarray:
    """``Dm``: the measured signals' instantaneous response to the command (zero where the
    algebraic-loop inverse left only round-off)."""
    from ..sim.model import _couples

    Dm = np.array([P.Lr[m, ui] for m in meas], float)
    for a, m in enumerate(meas):
        if not _couples(P, P.signals[m].src, ui):
            Dm[a] = 0.0
    return Dm


def _close(Fz, Fu, Em, Dm, dig, computation_delay: bool) -> tuple[np.ndarray, np.ndarray]:
    """``(A0, A1)``: the discrete closed loop is ``A0 + k A1`` with the command scaled by ``k``,
    for the plant ``z+ = Fz z + Fu u``, measurement ``m = Em z + Dm u_held``."""
    n = Fz.shape[0]
    nd = dig.Ad.shape[0]
    Dd, Cd, Ad, Bd = dig.Dd[0], (dig.Cd[0] if nd else np.zeros(0)), dig.Ad, dig.Bd
    held = computation_delay or bool(np.any(Dm))
    N = n + nd + (1 if held else 0)
    w = N - 1  # the held command's state (when there is one)
    A0, A1 = np.zeros((N, N)), np.zeros((N, N))
    A0[:n, :n] = Fz
    if nd:
        A0[n:n + nd, :n] = Bd @ Em
        A0[n:n + nd, n:n + nd] = Ad
        if held:
            A0[n:n + nd, w] = Bd @ Dm
    if not computation_delay:
        # u[k] = k (Cd xc + Dd m[k]) is applied at once; m[k] sees u[k-1] (state w)
        A1[:n, :n] = np.outer(Fu, Dd @ Em)
        if nd:
            A1[:n, n:n + nd] = np.outer(Fu, Cd)
        if held:
            A1[:n, w] = Fu * float(Dd @ Dm)
            A1[w, :n] = Dd @ Em
            if nd:
                A1[w, n:n + nd] = Cd
            A1[w, w] = float(Dd @ Dm)
    else:
        # u applied at k is the command computed at k-1 (state w)
        A0[:n, w] = Fu
        A1[w, :n] = Dd @ Em
        if nd:
            A1[w, n:n + nd] = Cd
        A1[w, w] = float(Dd @ Dm)
    return A0, A1


def _loop_parts(model) -> tuple[np.ndarray, np.ndarray]:
    """``(A0, A1)`` of the delay-free sampled loop (the plant's ZOH transition is one ``expm``)."""
    P = model.plant
    Ts = model.digital.Ts
    n = P.n
    ui = P.input_index(model.command)
    meas = [P.index(s) for s in model.meas]
    Bu = P.Br[:, ui]
    M = np.zeros((n + 1, n + 1))
    M[:n, :n] = P.Ax * Ts
    M[:n, n] = Bu * Ts
    E = expm(M)
    return _close(E[:n, :n], E[:n, n], P.Lx[meas], _feedthrough(P, ui, meas), model.digital, model.computation_delay)


def _lifted_parts(model, q: int):
    """``(A0, A1, lifted)`` of the sampled loop of a delayed plant, ``q`` sub-steps a sample."""
    from .sampled_delay import lift_delayed_plant

    P = model.plant
    ui = P.input_index(model.command)
    meas = [P.index(s) for s in model.meas]
    taus = P.delay_seconds(model.delays)
    L = lift_delayed_plant(P, ui, meas, taus, model.digital.Ts, q)
    # the line stores the measured signals' left limits: they already contain the held command
    A0, A1 = _close(L.F, L.Fu, L.Em, np.zeros(len(meas)), model.digital, model.computation_delay)
    return A0, A1, L


#: Round-off guard: an eigenvalue within this many ``eps ||A||_1`` (``A`` balanced, as LAPACK
#: balances it) of the stability boundary is undecided (at extreme factors the loop matrix's norm
#: makes the eigenvalues near the boundary inexact).
ROUNDOFF = 1e3


def _guard(A) -> float:
    # the better of the two balancings (with permutations LAPACK isolates a block-triangular
    # matrix's diagonal blocks but may leave a huge coupling block unscaled)
    nb = min(float(np.linalg.norm(matrix_balance(A, permute=p, separate=False)[0], 1)) for p in (True, False))
    return ROUNDOFF * np.finfo(float).eps * nb


def _decided(m: float, A) -> float:
    """The margin ``m`` (``< 0`` stable), or NaN when it is within round-off of 0."""
    if abs(m) > ROUNDOFF * np.finfo(float).eps * float(np.linalg.norm(A, 1)):
        return m  # beyond the guard even without balancing (balancing lowers the norm)
    return m if abs(m) > _guard(A) else math.nan


def _eig_hidden(A, hidden: int) -> np.ndarray:
    z = np.linalg.eigvals(A)
    for _ in range(hidden):
        i = int(np.argmin(np.abs(z - 1.0)))
        if abs(z[i] - 1.0) < 1e-9:
            z = np.delete(z, i)
    return z


def _radius(A, hidden) -> tuple[float, complex]:
    z = _eig_hidden(A, hidden)
    if not z.size:
        return 0.0, 0j
    i = int(np.argmax(np.abs(z)))
    return float(np.abs(z[i])), complex(z[i])


#: The lifted loop's error estimate must stay below this for a verdict (|z| units).
LIFT_TOL = 1e-4


def sampled_stability(system, Ts: float, method: str = "zoh", prewarp_rad_s=None, computation_delay: bool = False,
                      margins: bool = True) -> SampledResult:
    """Stability of the coupled system with its controller run at sample time ``Ts`` (s).

    ``margins=False`` skips the search of the command factor's stable range (the gain margins are
    then ``None`` and ``stable_factors`` empty): for callers that need only the verdict and ``|z|``.
    """
    if not (Ts > 0 and math.isfinite(Ts)):
        raise AnalysisError(f"must be > 0, got {Ts}", "Ts")
    try:
        return _sampled_stability(system, Ts, method, prewarp_rad_s, computation_delay, margins)
    except (np.linalg.LinAlgError, OverflowError, FloatingPointError, ValueError) as e:
        if isinstance(e, AnalysisError) or (type(e) is ValueError and "inf" not in str(e).lower()):
            raise
        # a sample time so long against the loop's dynamics that exp(A Ts) overflows (a rate of 1e-300 Hz)
        raise AnalysisError(f"the sample time Ts = {Ts:g} s (a rate of {1 / Ts:g} Hz) is too long for the loop's "
                            f"dynamics: its discretisation overflows ({type(e).__name__})", "Ts") from None


def _sampled_stability(system, Ts, method, prewarp_rad_s, computation_delay, margins) -> SampledResult:
    from ..sim.model import build_sim_model
    from .exact import stability

    model = build_sim_model(system, Ts=Ts, discretization=method, prewarp_rad_s=prewarp_rad_s,
                            computation_delay=computation_delay, linear=True)
    hidden = system.hidden_integrators
    notes = []
    if hidden:
        notes.append(f"{hidden} eigenvalue(s) at z = 1 removed: the position integrator no force sees")
    Dm = _feedthrough(model.plant, model.plant.input_index(model.command), [model.plant.index(s) for s in model.meas])
    if np.any(Dm):
        notes.append(
            "the measured " + ", ".join(s for s, d in zip(model.meas, Dm) if d) + f" responds instantly to "
            f"{model.command}: each sample measures before its command is applied (it sees the command held "
            "from the previous sample), so the sampled loop has no algebraic loop"
        )
    err = 0.0
    if model.plant.delayed:
        from .sampled_delay import substeps

        q = substeps(model.plant.delay_seconds(model.delays), Ts)
        A0c, A1c, _ = _lifted_parts(model, q)
        A0, A1, L = _lifted_parts(model, 2 * q)
        hidden_left = hidden
        rho_c, _ = _radius(A0c + A1c, hidden_left)
        rho, zi = _radius(A0 + A1, hidden_left)
        err = abs(rho - rho_c) / 3.0  # second order: the finer result is off by about a third of the change
        # the margins are searched on the coarser lifting (half the size): its own error is about 4/3 of the change
        A0m, A1m, err_m = A0c, A1c, abs(rho - rho_c) * 4.0 / 3.0
        notes.append(
            f"reflex delays ({', '.join(f'{t:g} s' for t in L.taps)}): the sampled loop is lifted over one sample "
            f"with a delay line of {L.q} sub-steps of {L.h:.3g} s a sample (whole sub-steps exact taps, fractional "
            f"parts interpolated; the history between sub-steps taken linear, the plant integrated exactly over "
            f"each); |z| = {rho:.8g} with {L.q} sub-steps, {rho_c:.8g} with {q}: estimated error {err:.1g}"
        )
    else:
        A0, A1 = _loop_parts(model)
        hidden_left = hidden
        rho, zi = _radius(A0 + A1, hidden_left)
        A0m, A1m, err_m = A0, A1, 0.0
    s_eq = complex(np.log(zi) / Ts) if zi != 0 else complex(-math.inf, 0.0)
    stable = rho < 1.0 - 1e-12 - err
    if err and abs(rho - 1.0) <= err:
        notes.append(f"the spectral radius {rho:.8g} is within its error estimate {err:.1g} of 1: the verdict "
                     "'unstable' is not certain (raise the rate or check by simulation)")
    cont = stability(system)

    def sampled_margin(k):
        A = A0m + k * A1m
        zz = _eig_hidden(A, hidden_left)
        return _decided(float(np.max(np.abs(zz))) - 1.0 + 1e-12 + err_m, A) if zz.size else -1.0

    if not margins:
        notes.append("gain margins not computed (margins=False)")
        return SampledResult(
            Ts=Ts, method=method, computation_delay=computation_delay, stable=stable, spectral_radius=rho,
            rightmost_root=s_eq, continuous_rightmost_root=cont.rightmost_root, gain_margin=None,
            continuous_gain_margin=None, spectral_radius_error=err, notes=notes,
        )
    # the lifted loop of a delayed plant has hundreds of states: a coarser search there (said in the notes)
    per = 8 if A0m.shape[0] <= 60 else 3
    kmax = 1e16 if A0m.shape[0] <= 60 else 1e8
    fr = factor_range(sampled_margin, k_min=1.0 / kmax, k_max=kmax, per_decade=per, what="the sampled command")
    notes += [f"sampled loop: {n}" for n in fr.notes]
    cfr = None
    if not model.plant.delayed:
        # continuous loop: scale the command in the continuous cut loop
        contm = build_sim_model(system, Ts=None, limits=_no_limits(), linear=True, force_cut=True)
        C0, R, b = _continuous_loop(contm)

        def cont_margin(k):
            den = 1.0 - k * b
            if abs(den) < 1e-12:
                return math.inf  # ill-posed: the algebraic loop has no solution at this factor
            A = C0 + (k / den) * R
            ev = _eig_hidden_cont(A, hidden)
            if not ev.size:
                return -1.0
            i = int(np.argmax(ev.real + 1e-9 * np.maximum(1.0, np.abs(ev))))
            m = float(ev[i].real + 1e-9 * max(1.0, abs(ev[i])))
            # the rightmost eigenvalue's real part is known to about eps ||A|| (balanced)
            return _decided(m, A)

        cfr = factor_range(cont_margin, what="the continuous command")
        notes += [f"continuous loop: {n}" for n in cfr.notes]
    else:
        notes.append("continuous gain margins not computed with delays (see `strongarm delays` and --gain)")
    return SampledResult(
        Ts=Ts, method=method, computation_delay=computation_delay, stable=stable,
        spectral_radius=rho, rightmost_root=s_eq, continuous_rightmost_root=cont.rightmost_root,
        gain_margin=fr.upper, continuous_gain_margin=cfr.upper if cfr else None,
        gain_margin_lower=fr.lower, continuous_gain_margin_lower=cfr.lower if cfr else None,
        stable_factors=fr.intervals, continuous_stable_factors=cfr.intervals if cfr else None,
        spectral_radius_error=err, factor_search_max=fr.k_max, continuous_factor_search_max=cfr.k_max if cfr else None,
        notes=notes,
    )


def _no_limits():
    from ..sim.model import Limits

    return Limits()


def _continuous_loop(model):
    """``(A0, R, b)``: the continuous cut loop's state matrix with the command scaled by ``k`` is
    ``A0 + k / (1 - k b) R``.

    With a measured signal responding instantly to the command (``Dm``) the loop is algebraic:
    ``u = k (cC xc + cD (Cm x + Dm u))`` is solved as ``u = k (cC xc + cD Cm x) / (1 - k b)``,
    ``b = cD Dm``; at ``k b = 1`` it is ill-posed (counted as unstable)."""
    P, C = model.plant, model.controller
    ui = P.input_index(model.command)
    meas = [P.index(s) for s in model.meas]
    oi = C.index(model.command)
    order = [C.input_index(s) for s in model.meas]
    cA, cB = C.Ax, C.Br[:, order]
    cC, cD = C.Lx[oi], C.Lr[oi, order]
    Cm = P.Lx[meas]
    Dm = _feedthrough(P, ui, meas)
    b = float(cD @ Dm)
    Bu = P.Br[:, ui]
    n, nc = P.n, C.n
    # u = g(k) (cD Cm x + cC xc) with g = k / (1 - k b)
    K = np.concatenate([cD @ Cm, cC]) if nc else cD @ Cm
    Bfull = np.concatenate([Bu, cB @ Dm]) if nc else Bu
    A0 = np.zeros((n + nc, n + nc))
    A0[:n, :n] = P.Ax
    if nc:
        A0[n:, :n] = cB @ Cm
        A0[n:, n:] = cA
    return A0, np.outer(Bfull, K), b


def _eig_hidden_cont(A, hidden):
    ev = np.linalg.eigvals(A)
    for _ in range(hidden):
        i = int(np.argmin(np.abs(ev)))
        if abs(ev[i]) < 1e-9 * max(1.0, float(np.max(np.abs(ev)))):
            ev = np.delete(ev, i)
    return ev
