"""Block-diagram equations -> a linear state-space model with delays, for simulation.

The same signal equations that :class:`strongarm.diagram.Diagram` solves
symbolically are realised here in the time domain, row by row::

    D_i(s) w_i = sum_j N_ij(s) e^{-s tau_ij} w_j        (one row per signal)

Each row is realised in observable canonical form over its common
denominator ``D_i`` (normalised monic, then diagonally balanced).  A term
whose numerator degree exceeds ``deg D_i`` (an impedance such as
``S_h = 0.143 s^2 + s`` acting on the extender position, Part I eq. 43) is
split by polynomial division into a proper part and a polynomial part
``q(s) w_j``; the polynomial part uses *derivative outputs* of the source
row, ``w_j^(k) = C A^k x + C A^(k-1) B u`` (valid for ``k`` up to the source
row's relative degree, with feedthrough at equality), or the analytic
derivatives of an external input.  Delayed terms read their source from the
signal history.  The current-time relations form a linear algebraic loop
(e.g. the arm's inertia with the extender's acceleration) that is solved
once, when the model is assembled; a singular loop is refused as ill-posed.

The result, :class:`LinearModel`, evaluates::

    S   = Lx x + Ld S_del + Lr R          (all current signal values)
    x'  = Ax x + Bd S_del + Br R

where ``S`` collects every row output and derivative output used, ``S_del``
the delayed channels' values, and ``R`` the external inputs (and their
derivatives) at the current time.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.linalg import matrix_balance

from ..delay import QPoly
from ..diagram import common_denominator
from ..errors import ModelError, NotSupportedError
from ..lti import TF, as_tf

__all__ = ["Channel", "LinearModel", "assemble"]


@dataclass(frozen=True)
class Channel:
    """The ``k``-th derivative of signal ``src``, delayed by the exponent tuple ``exps``."""

    src: str
    k: int = 0
    exps: tuple = ()

    @property
    def delayed(self) -> bool:
        return any(self.exps)

    def current(self) -> "Channel":
        return Channel(self.src, self.k, ())


@dataclass
class _Row:
    name: str
    A: np.ndarray
    C: np.ndarray
    B: np.ndarray  # (n, len(inputs)) proper part
    D: np.ndarray  # (len(inputs),) feedthrough of each input channel
    inputs: list  # list[Channel]
    rel_degree: int  # smallest k with C A^(k-1) B != 0 (large if none)


@dataclass
class LinearModel:
    """A linear delay model assembled from signal equations (see module docstring).

    Attributes
    ----------
    n : int
        Number of states.
    signals : list of Channel
        The current-time channels in ``S`` (row outputs and derivative outputs).
    inputs : list of Channel
        External input channels in ``R`` (input name and derivative order).
    delayed : list of Channel
        Delayed channels in ``S_del`` (their current-time counterparts are in ``signals``).
    delay_names : tuple of str
    Lx, Ld, Lr, Ax, Bd, Br : numpy.ndarray
    state_rows : list of (str, slice)
        Which states belong to which signal's row.
    """

    n: int
    signals: list
    inputs: list
    delayed: list
    delay_names: tuple
    Lx: np.ndarray
    Ld: np.ndarray
    Lr: np.ndarray
    Ax: np.ndarray
    Bd: np.ndarray
    Br: np.ndarray
    state_rows: list = field(default_factory=list)

    def index(self, name: str, k: int = 0) -> int:
        try:
            return self.signals.index(Channel(name, k))
        except ValueError:
            raise ModelError(f"the model has no signal {name!r} (derivative {k})", "simulation") from None

    def input_index(self, name: str, k: int = 0) -> int | None:
        c = Channel(name, k)
        return self.inputs.index(c) if c in self.inputs else None

    def delay_seconds(self, values: dict) -> np.ndarray:
        """Delay (s) of each delayed channel at the given delay values."""
        out = []
        for c in self.delayed:
            tau = 0.0
            for nm, e in zip(self.delay_names, c.exps):
                if e:
                    if nm not in values:
                        raise ModelError(f"no value for delay {nm!r}", "delays")
                    tau += e * float(values[nm])
            out.append(tau)
        return np.asarray(out)


def _realize_row(name: str, terms: dict[str, TF], names: tuple) -> _Row:
    D, nums = common_denominator(terms)
    if not D.is_delay_free:
        raise NotSupportedError(
            f"signal {name!r}: a delay in a denominator cannot be simulated directly; "
            "give the block's internal equations instead", "simulation"
        )
    d = D.at_zero_delay().astype(float)
    lead = d[0]
    d = d / lead
    n = len(d) - 1
    inputs: list[Channel] = []
    bcols: list[np.ndarray] = []
    dvals: list[float] = []
    for src, q in nums.items():
        qn = q.with_names(names) if q.names != names and q.names else q
        for exps, c in qn.terms.items():
            e = tuple(exps) if qn.names else tuple(0 for _ in names)
            if qn.names and qn.names != names:
                e = tuple(exps)
            if not any(e):
                e = ()  # undelayed channels are keyed without exponents
            c = np.asarray(c, float) / lead
            quo, rem = (np.zeros(1), c) if len(c) <= n else np.polydiv(c, d)
            if len(c) > n:
                quo = np.atleast_1d(quo)
            # polynomial part: quo[-1] is the static feedthrough, quo[-1-k] multiplies s^k
            rem = np.concatenate([np.zeros(max(0, n - len(rem))), rem])[-n:] if n else np.zeros(0)
            if len(c) <= n:
                rem = np.concatenate([np.zeros(n - len(c)), c]) if n else np.zeros(0)
                quo = np.zeros(1)
            deg_q = len(quo) - 1
            # channel k = 0: proper remainder + static feedthrough (skipped when both vanish,
            # e.g. a pure derivative term s w_j)
            d0 = float(quo[-1]) if deg_q >= 0 else 0.0
            if d0 != 0.0 or (n and np.any(rem)):
                inputs.append(Channel(src, 0, e))
                bcols.append(rem.copy() if n else np.zeros(0))
                dvals.append(d0)
            for k in range(1, deg_q + 1):
                coef = float(quo[-1 - k])
                if coef != 0.0:
                    inputs.append(Channel(src, k, e))
                    bcols.append(np.zeros(n))
                    dvals.append(coef)
    if n:
        # observable canonical form: x1' = -a1 x1 + x2 + b1 u, ..., y = x1
        A = np.zeros((n, n))
        A[:, 0] = -d[1:]
        A[: n - 1, 1:] = np.eye(n - 1)
        B = np.column_stack(bcols) if bcols else np.zeros((n, 0))
        C = np.zeros((1, n))
        C[0, 0] = 1.0
        if not (np.all(np.isfinite(A)) and np.all(np.isfinite(B))):
            raise ModelError("a realisation of the model is not finite (a parameter overflows its arithmetic)",
                             "model")
        # balance the coordinates: states of similar size for RK4
        _, (sc, _) = matrix_balance(A, permute=False, separate=True)
        T = sc
        A = A * T[None, :] / T[:, None]
        B = B / T[:, None]
        C = C * T[None, :]
    else:
        A = np.zeros((0, 0))
        B = np.zeros((0, len(inputs)))
        C = np.zeros((1, 0))
    Dv = np.asarray(dvals)
    rel = 10**6
    if n and B.shape[1]:
        M = C.copy()
        for k in range(1, n + 2):
            if np.any(np.abs(M @ B) > 1e-14 * max(1.0, np.max(np.abs(B)))):
                rel = k
                break
            M = M @ A
    if np.any(Dv != 0):
        rel = 0
    return _Row(name, A, C, B, Dv, inputs, rel)


def _qkey(q: QPoly):
    return (q.names, tuple(sorted((e, c.tobytes()) for e, c in q.terms.items())))


_ROW_CACHE: dict = {}
"""Realised rows by their equations (batches rebuild many models that share most rows)."""


def row_input_maps(rows: dict, sidx: dict, didx: dict, ridx: dict) -> tuple[dict, dict, dict]:
    """Each row's input vector as a linear map of (S, S_del, R): ``U_r = PS S + Pd Sd + Pr R``,
    0/1 selection matrices by row name (the structure only: shared by every sample of a batch)."""
    nS, nD, nR = len(sidx), len(didx), len(ridx)
    row_PS, row_Pd, row_Pr = {}, {}, {}
    for name, r in rows.items():
        m = len(r.inputs)
        PS, Pd, Pr = np.zeros((m, nS)), np.zeros((m, nD)), np.zeros((m, nR))
        for a, ch in enumerate(r.inputs):
            if ch.delayed:
                Pd[a, didx[ch]] = 1.0
            elif ch.src in rows:
                PS[a, sidx[ch]] = 1.0
            else:
                Pr[a, ridx[ch]] = 1.0
        row_PS[name], row_Pd[name], row_Pr[name] = PS, Pd, Pr
    return row_PS, row_Pd, row_Pr


def assemble(
    equations: dict[str, dict[str, object]],
    external: list[str],
    delay_names: tuple = (),
) -> LinearModel:
    """Realise signal equations as a :class:`LinearModel`.

    Parameters
    ----------
    equations : dict
        ``{signal: {source: TF or number}}``, as for :class:`~strongarm.diagram.Diagram`.
    external : list of str
        External inputs (their derivatives are requested as needed).
    delay_names : tuple of str
        Names of the delays the terms may carry (sorted).
    """
    names = tuple(sorted(delay_names))
    rows: dict[str, _Row] = {}
    for name, terms in equations.items():
        tfs = {}
        for src, g in terms.items():
            t = as_tf(g)
            if t.is_zero:
                continue
            if t.num.names and t.num.names != names:
                t = TF._raw(t.num.with_names(names), t.den)
            tfs[src] = t
        key = (name, names, tuple((src, _qkey(t.num), _qkey(t.den)) for src, t in tfs.items()))
        row = _ROW_CACHE.get(key)  # exact key: the coefficient bytes themselves
        if row is None:
            row = _realize_row(name, tfs, names)
            if len(_ROW_CACHE) > 4096:
                _ROW_CACHE.clear()
            _ROW_CACHE[key] = row
        rows[name] = row
    known = set(rows) | set(external)
    for r in rows.values():
        for ch in r.inputs:
            if ch.src not in known:
                raise ModelError(f"signal {r.name!r} uses {ch.src!r}, which is not defined", "simulation")

    # which derivative channels are needed (closure over rows' derivative outputs)
    need: set = set()
    for r in rows.values():
        for ch in r.inputs:
            need.add(ch.current())
    for name in rows:
        need.add(Channel(name, 0))
    # a derivative of a row output with feedthrough needs its inputs at that time (same k = rel)
    sig_channels = sorted({c for c in need if c.src in rows}, key=lambda c: (c.src, c.k))
    in_channels = sorted({c for c in need if c.src in external}, key=lambda c: (c.src, c.k))
    for c in sig_channels:
        r = rows[c.src]
        if c.k > 0 and c.k > r.rel_degree:
            raise NotSupportedError(
                f"signal {c.src!r} would have to be differentiated {c.k} time(s) but its relative "
                f"degree is {r.rel_degree}: an improper term acts on a signal that is not smooth enough",
                "simulation",
            )
    delayed = sorted({ch for r in rows.values() for ch in r.inputs if ch.delayed}, key=lambda c: (c.src, c.k, c.exps))
    for ch in delayed:
        if ch.current() not in sig_channels and ch.current() not in in_channels:
            raise ModelError(f"internal: delayed channel {ch} has no current counterpart", "simulation")
    # state layout
    offs = {}
    n = 0
    state_rows = []
    for name, r in rows.items():
        offs[name] = n
        state_rows.append((name, slice(n, n + r.A.shape[0])))
        n += r.A.shape[0]
    nS, nD, nR = len(sig_channels), len(delayed), len(in_channels)
    sidx = {c: i for i, c in enumerate(sig_channels)}
    didx = {c: i for i, c in enumerate(delayed)}
    ridx = {c: i for i, c in enumerate(in_channels)}
    Ax = np.zeros((n, n))
    row_PS, row_Pd, row_Pr = row_input_maps(rows, sidx, didx, ridx)
    for name, r in rows.items():
        sl = slice(offs[name], offs[name] + r.A.shape[0])
        Ax[sl, sl] = r.A
    # algebraic relations: S = Kx x + KS S + Kd Sd + Kr R
    Kx, KS, Kd, Kr = np.zeros((nS, n)), np.zeros((nS, nS)), np.zeros((nS, nD)), np.zeros((nS, nR))
    for c, i in sidx.items():
        r = rows[c.src]
        sl = slice(offs[c.src], offs[c.src] + r.A.shape[0])
        if c.k == 0:
            Kx[i, sl] = r.C[0]
            KS[i] += r.D @ row_PS[c.src]
            Kd[i] += r.D @ row_Pd[c.src]
            Kr[i] += r.D @ row_Pr[c.src]
        else:
            CA = r.C[0].copy()
            for _ in range(c.k):
                CA = CA @ r.A
            Kx[i, sl] = CA
            if c.k == r.rel_degree:
                CAB = r.C[0].copy()
                for _ in range(c.k - 1):
                    CAB = CAB @ r.A
                fb = CAB @ r.B
                KS[i] += fb @ row_PS[c.src]
                Kd[i] += fb @ row_Pd[c.src]
                Kr[i] += fb @ row_Pr[c.src]
    M = np.eye(nS) - KS
    Minv = np.zeros((0, 0))
    singular = False
    if nS:
        try:
            Minv = np.linalg.inv(M)
            # 1-norm condition number (cheap, an upper-bound-type estimate like LAPACK's)
            singular = not np.all(np.isfinite(Minv)) or np.linalg.norm(M, 1) * np.linalg.norm(Minv, 1) > 1e12
        except np.linalg.LinAlgError:
            singular = True
    if singular:
        raise ModelError(
            "the interconnection has a singular algebraic loop (ill-posed): "
            + ", ".join(f"{c.src}^({c.k})" if c.k else c.src for c, i in sidx.items() if np.any(KS[i])),
            "simulation",
        )
    Lx, Ld, Lr = Minv @ Kx, Minv @ Kd, Minv @ Kr
    # dynamics: x_r' = A x_r + B U_r
    Bd = np.zeros((n, nD))
    Br = np.zeros((n, nR))
    for name, r in rows.items():
        if not r.A.shape[0]:
            continue
        sl = slice(offs[name], offs[name] + r.A.shape[0])
        BPS = r.B @ row_PS[name]
        Ax[sl, :] += BPS @ Lx
        Bd[sl, :] += BPS @ Ld + r.B @ row_Pd[name]
        Br[sl, :] += BPS @ Lr + r.B @ row_Pr[name]
    for ch in delayed:
        if ch.current() in ridx:
            raise NotSupportedError(
                f"a delayed external input ({ch.src}) is not supported; delay its signal inside the model",
                "simulation",
            )
    return LinearModel(
        n=n,
        signals=sig_channels,
        inputs=in_channels,
        delayed=delayed,
        delay_names=names,
        Lx=Lx,
        Ld=Ld,
        Lr=Lr,
        Ax=Ax,
        Bd=Bd,
        Br=Br,
        state_rows=state_rows,
    )
