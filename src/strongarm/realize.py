"""Minimal state-space realisations of delay-free transfer matrices.

:func:`realize` turns a ``p x m`` matrix of delay-free :class:`~strongarm.lti.TF`
(for instance the closed-loop maps ``w_i / r_k = N_ik / Delta`` that
:mod:`strongarm.diagram` gives by Cramer's rule) into a :class:`StateSpace`
``(A, B, C, D)`` that is controllable and observable and whose transfer matrix
equals the input on the imaginary axis to about ``1e-10`` of each entry's
peak magnitude (pointwise relative accuracy is not kept at a transmission
zero or far down a roll-off: no state-space evaluation keeps it).  It is the
bridge from the exact polynomial algebra to time simulation.

Method
------

1. **Scale the Laplace variable.**  ``s = rho t`` where ``rho`` is the power of
   two nearest the degree-weighted geometric mean of the non-zero pole
   magnitudes of the denominators, so that in ``t`` the poles are of order one
   and a companion matrix does not mix ``1e-6`` with ``1e10``.  The
   coefficients are scaled by ``ldexp`` and the scaling is undone at the end by
   ``A = rho A_t``, ``B = rho B_t`` (``C``, ``D`` unchanged, since
   ``D + C (s/rho - A_t)^-1 B_t = D + C (s - rho A_t)^-1 rho B_t``); both are
   exact in floating point because ``rho`` is a power of two.
2. **Canonical form by columns (or rows).**  Each column is realised in
   controller form, one companion block per *distinct* denominator of the
   column (denominators equal up to a constant, to ``8 eps`` coefficient-wise,
   share a block, as all Cramer maps over ``Delta`` do), the blocks stacked
   block-diagonally.  No least common denominator is formed (that needs a
   numerical polynomial GCD); step 4 merges repeated poles instead.  The rows
   (observer form, by duality) are used when they give fewer states.  An entry
   whose numerator is its denominator times a constant, to ``8 eps``, is that
   constant.
3. **Balance** the states by an exact power-of-two diagonal similarity that
   equalises row and column norms of ``[[A, B], [C, 0]]`` (the Parlett-Reinsch
   iteration of LAPACK ``dgebal`` on the states only, like SLICOT ``TB01ID``),
   with every column of ``B`` and row of ``C`` first scaled to ``||A||_F`` so
   that signal units do not steer it.
4. **Reduce by local decisions per eigenvalue cluster** ("modal" method).
   Real Schur form (exactly zero columns of ``A`` -- the integrators of a
   factor ``s^k`` in controller form -- are deflated first, so integrators
   stay exact); eigenvalues closer than ``1e-3`` relative (copies of one pole
   from several columns, the split roots of a multiple pole) form a cluster;
   clusters are made contiguous (``dtrsen``) and decoupled by Sylvester
   equations (``dtrsyl``), two clusters being merged instead when the
   decoupling transformation would have ``||X||_F > 1e3``.  A cluster's
   contribution ``C_k (s - A_k)^-1 B_k`` has McMillan degree equal to the rank
   of its local Hankel matrix ``H_k = [C_k; C_k N; ...] [B_k, N B_k, ...]``
   with ``N = (A_k - mu_k) / nu_k`` (its Laurent expansion about the cluster
   mean ``mu_k``, at the cluster's own scale ``nu_k = max(|lambda|, 1e-3)``);
   for a simple pole this is the rank of the residue matrix (Gilbert's
   realisation).  The kept directions of each cluster come from the SVD of
   ``H_k`` and the cluster is projected onto them (oblique projection
   ``L_r A_k R_r`` with ``L_r R_r = I``; a cluster that keeps all its
   directions is left as it is).  The result is block diagonal, one block
   per kept cluster, which is also good for simulation.
5. **Check, balance, unscale.**  The reduced system is compared with the
   unreduced one on a frequency grid (pole magnitudes and damped frequencies,
   8 points per decade two decades beyond them); see ``_VERIFY_TOL`` below.
   Then step 3 again, then step 1 undone.

Why not the orthogonal staircase (SLICOT ``TB01PD``)?  It decides ranks
block by block along a Krylov chain; the genuine links of the chain of a
stacked companion realisation can be small (``3e-4`` for the Part I maps),
and rounding in a later block is amplified by their product: for the 4 x 2
closed-loop maps of ``kazerooni1990`` (McMillan degree 6, residue matrices of
rank 1 to ``1e-16``) the staircase meets a spurious ``3.5e-9`` link and keeps
12 states at any tolerance below that.  The cluster decisions never form such
products.  ``method="staircase"`` keeps the staircase for comparison.

Tolerances
----------

A Hankel direction of cluster ``k`` with singular value ``sigma`` is dropped
when either

* its *gain* ``sigma / (nu_k * ref)`` is at most ``tol`` (default
  :data:`DEFAULT_TOL` ``= 1e-12``), where ``ref`` is the largest gain of all
  clusters and of ``D``, and every output row and input column was scaled so
  that its largest contribution is one (units-invariant).  Dropping it
  changes the transfer matrix by about ``tol`` of its size (``tol / zeta``
  near a pole of damping ``zeta``), well inside ``1e-10``; a pole-zero pair
  common to ``1e-14`` relative has gain ``~1e-14`` and goes, one common to
  ``1e-8`` stays;
* or ``sigma`` is at most ``30`` times the cluster's rounding level
  ``eps * max(||A|| / nu_k, 1) * ||C|| ||V_k|| ||W_k|| ||B||`` (the backward
  error ``eps ||A||`` of the Schur form seen at the cluster's scale, through
  the decoupling transformation ``V_k``, ``W_k``).  Measured on the
  single-pole clusters of 750 random 1..4 x 1..4 systems of known McMillan
  degree (pole magnitudes spread over one to five decades), directions that
  exist only through rounding lay below 5.5 times this level and genuine ones
  above 2.4e2 times it.  Without this rule the copies of a slow pole in a
  widely spread system keep spurious directions with gains up to ``5e-11``.

``_VERIFY_TOL = 1e-8`` (or ``100 tol`` if larger): if the reduction deviates
from the unreduced realisation by more than this (per entry, relative to its
peak on the grid), it is redone without the rounding-level rule, then keeping
everything but exact zeros; if none passes,
:class:`~strongarm.errors.AnalysisError` says so (pole spreads beyond about
five decades, where the Schur form itself no longer resolves the slow poles).
``info["deviation"]`` reports the measured deviation, ``info["rule"]`` which
rule was used, and ``info["clusters"]`` every decision (``gains`` and
``noise`` = ``sigma`` over the rounding level).

The cluster tolerance ``1e-3`` holds the copies of one pole (they differ by
``eps`` times the eigenvalue condition number) and the split roots of a
multiple pole (``~1.5e-8`` for a double, ``6e-6`` for a triple, ``1e-4`` for a
quadruple root).  The decoupling limit ``||X||_F <= 1e3`` adds at most about
``1e3 eps`` of rounding per split; a tighter limit merges distinct poles into
large clusters whose Krylov powers hide genuine directions (a limit of 10 gave
O(1) errors on five-decade systems), a looser one costs accuracy.

For simulation the result is well conditioned: the eigenvector matrix of
``A`` has condition number 1.0-2.0 for the seed systems' closed-loop maps,
against 5e5-5e8 for the controller-canonical form of one map over ``Delta``.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType

import numpy as np

from . import _poly
from .errors import AnalysisError, ModelError, NotSupportedError
from .lti import TF, TFMatrix
from ._reduction import NOISE_FACTOR_DEFAULT, balance, reduce_modal, reduce_staircase

__all__ = ["StateSpace", "realize", "minreal", "DEFAULT_TOL"]

DEFAULT_TOL = 1e-12
"""Default relative tolerance of the reduction (gain of a dropped direction)."""

_EPS = np.finfo(float).eps
_GROUP_RTOL = 8 * _EPS  # denominators (and num = k den) equal to rounding
_VERIFY_TOL = 1e-8  # a-posteriori check of a reduction


# --------------------------------------------------------------------- type
@dataclass(frozen=True, eq=False)
class StateSpace:
    """A continuous-time state-space system ``x' = A x + B u``, ``y = C x + D u``.

    Immutable: the arrays are stored as read-only float copies.

    Parameters
    ----------
    A : array_like, shape (n, n)
    B : array_like, shape (n, m)
    C : array_like, shape (p, n)
    D : array_like, shape (p, m)
        ``n = 0`` (a static gain ``D``) is allowed; give ``A`` as
        ``np.zeros((0, 0))``, ``B`` as ``np.zeros((0, m))`` and ``C`` as
        ``np.zeros((p, 0))``.
    info : mapping, optional (keyword only)
        Read-only record of how the system was obtained; :func:`realize` and
        :func:`minreal` put the time scale ``rho``, the canonical form, the
        reduction decisions and the checked ``deviation`` there.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    info: Mapping = field(default_factory=dict, repr=False, kw_only=True)

    def __post_init__(self):
        mats = {}
        for name in ("A", "B", "C", "D"):
            x = np.array(getattr(self, name), dtype=float, copy=True)
            if x.ndim != 2:
                raise ModelError(f"must be a 2-D array, got {x.ndim} dimension(s)", name)
            if not np.all(np.isfinite(x)):
                raise ModelError("entries must be finite", name)
            mats[name] = x
        A, B, C, D = (mats[k] for k in "ABCD")
        n = A.shape[0]
        p, m = D.shape
        if A.shape != (n, n):
            raise ModelError(f"must be square, got shape {A.shape}", "A")
        if B.shape != (n, m):
            raise ModelError(f"must have shape {(n, m)} to match A and D, got {B.shape}", "B")
        if C.shape != (p, n):
            raise ModelError(f"must have shape {(p, n)} to match A and D, got {C.shape}", "C")
        for k, x in mats.items():
            x.setflags(write=False)
            object.__setattr__(self, k, x)
        object.__setattr__(self, "info", MappingProxyType(dict(self.info)))

    @property
    def n(self) -> int:
        """Number of states."""
        return self.A.shape[0]

    @property
    def ninputs(self) -> int:
        return self.D.shape[1]

    @property
    def noutputs(self) -> int:
        return self.D.shape[0]

    def poles(self) -> np.ndarray:
        """Eigenvalues of ``A``, sorted by real then imaginary part."""
        if self.n == 0:
            return np.zeros(0, dtype=complex)
        return np.sort_complex(np.linalg.eigvals(self.A).astype(complex))

    def __call__(self, s) -> np.ndarray:
        """Transfer matrix ``D + C (s I - A)^-1 B`` at complex ``s``: shape ``s.shape + (p, m)``.

        Raises :class:`AnalysisError` if some ``s`` is an (exact) eigenvalue of ``A``.
        """
        s = np.asarray(s, dtype=complex)
        flat = s.reshape(-1)
        p, m = self.D.shape
        out = np.broadcast_to(self.D.astype(complex), (flat.size, p, m)).copy()
        if self.n and flat.size:
            M = flat[:, None, None] * np.eye(self.n) - self.A
            try:
                X = np.linalg.solve(M, np.broadcast_to(self.B.astype(complex), (flat.size, self.n, m)))
            except np.linalg.LinAlgError:
                raise AnalysisError("a frequency point is a pole of the realisation", "s") from None
            out += self.C @ X
        return out.reshape(s.shape + (p, m))

    def freqresp(self, omega) -> np.ndarray:
        """``G(j omega)`` for angular frequencies ``omega`` (rad/s): shape ``(F, p, m)``."""
        w = np.atleast_1d(np.asarray(omega, dtype=float))
        if w.ndim != 1:
            raise ModelError("must be a 1-D array of frequencies", "omega")
        return self(1j * w)

    def dcgain(self, tol: float | None = None) -> np.ndarray:
        """``lim_{s -> 0} G(s)``, shape ``(p, m)``, like :meth:`TF.dcgain`.

        Each entry is reduced to its own minimal realisation first (so a pole
        at ``s = 0`` that only other entries see does not make it infinite).
        An entry with a pole at the origin gives ``+-inf``, the sign read from
        ``G`` at a small positive ``s`` (``1e-6`` times the smallest non-zero
        pole magnitude of that entry).
        """
        p, m = self.D.shape
        out = self.D.copy()
        if self.n == 0:
            return out
        tol = DEFAULT_TOL if tol is None else float(tol)
        for i in range(p):
            for j in range(m):
                e = minreal(StateSpace(self.A, self.B[:, j:j + 1], self.C[i:i + 1, :], self.D[i:i + 1, j:j + 1]), tol)
                if e.n == 0:
                    continue
                sv = np.linalg.svd(e.A, compute_uv=False)
                if sv[-1] > tol * max(sv[0], np.finfo(float).tiny):
                    out[i, j] = self.D[i, j] - float((e.C @ np.linalg.solve(e.A, e.B))[0, 0])
                    continue
                lam = np.abs(e.poles())
                nz = lam[lam > tol * max(lam.max(), np.finfo(float).tiny)]
                s0 = 1e-6 * (nz.min() if nz.size else 1.0)
                g = e(np.array([s0]))[0, 0, 0].real
                out[i, j] = np.copysign(np.inf, g)
        return out

    def to_control(self):
        """A :class:`control.StateSpace` with the same matrices."""
        import control

        return control.ss(np.array(self.A), np.array(self.B), np.array(self.C), np.array(self.D))

    def __repr__(self) -> str:
        return f"StateSpace(n={self.n}, inputs={self.ninputs}, outputs={self.noutputs})"


# ---------------------------------------------------------------- helpers
def _entry_polys(g: TF, field: str) -> tuple[np.ndarray, np.ndarray]:
    if not g.is_delay_free:
        raise NotSupportedError(
            f"delays must be cut into delay channels first ({field} has delays "
            f"{', '.join(g.delay_names)})",
            "realize",
        )
    num = np.asarray(g.num.at_zero_delay(), dtype=float)
    den = np.asarray(g.den.at_zero_delay(), dtype=float)
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
        raise ModelError("transfer function coefficients must be finite", field)
    num, den = _poly.trim(num), _poly.trim(den)
    if _poly.is_zero(den):
        raise ModelError("the denominator must not be zero", field)
    if not _poly.is_zero(num) and len(num) > len(den):
        g.require_proper(field)
    if len(num) == len(den) > 1 and _same_den(_monic(num), _monic(den)):
        # numerator = k * denominator to rounding: the constant k (no dynamics
        # made of rounding errors)
        return np.array([num[0] / den[0]]), np.ones(1)
    return num, den


def _as_entries(entries) -> list[list[tuple[np.ndarray, np.ndarray]]]:
    mat = entries if isinstance(entries, TFMatrix) else TFMatrix(entries)
    p, m = mat.shape
    return [[_entry_polys(mat[i, j], f"entries[{i},{j}]") for j in range(m)] for i in range(p)]


def _monic(den: np.ndarray) -> np.ndarray:
    return den / den[0]


def _same_den(a: np.ndarray, b: np.ndarray) -> bool:
    return len(a) == len(b) and bool(np.all(np.abs(a - b) <= _GROUP_RTOL * np.abs(b)))


def _groups(column: list[tuple[np.ndarray, np.ndarray]]) -> list[tuple[np.ndarray, list[int]]]:
    """Group the dynamic, non-zero entries of one column by (monic) denominator."""
    groups: list[tuple[np.ndarray, list[int]]] = []
    for i, (num, den) in enumerate(column):
        if _poly.is_zero(num) or len(den) == 1:
            continue
        md = _monic(den)
        for d, members in groups:
            if _same_den(md, d):
                members.append(i)
                break
        else:
            groups.append((md, [i]))
    return groups


def _time_scale(E) -> float:
    """Power of two nearest the degree-weighted geometric mean of the pole magnitudes."""
    logs, weights = 0.0, 0
    seen: list[np.ndarray] = []
    for row in E:
        for num, den in row:
            if len(den) == 1 or _poly.is_zero(num):
                continue
            md = _monic(den)
            if any(_same_den(md, d) for d in seen):
                continue
            seen.append(md)
            k = len(md) - 1 - _poly.trailing_zeros(md)
            if k > 0:
                logs += k * np.log2(_poly.scale_factor(md))
                weights += k
    if not weights:
        return 1.0
    return float(2.0 ** int(np.round(logs / weights)))


def _controller_form(E, rho: float):
    """Stack, column by column, controller forms over each distinct denominator (in ``t = s / rho``)."""
    p, m = len(E), len(E[0])
    D = np.zeros((p, m))
    blocks = []  # (A_blk, j, C_blk)
    for j in range(m):
        col = [E[i][j] for i in range(p)]
        for i, (num, den) in enumerate(col):
            if not _poly.is_zero(num) and len(num) == len(den):
                D[i, j] = num[0] / den[0]
        for md, members in _groups(col):
            n = len(md) - 1
            e = -int(np.log2(rho)) * np.arange(1, n + 1)  # coefficient k times rho^-k, exactly
            a = np.ldexp(md[1:], e)
            Ab = np.zeros((n, n))
            Ab[0, :] = -a
            Ab[1:, :-1] = np.eye(n - 1)
            Cb = np.zeros((p, n))
            for i in members:
                num, den = col[i]
                nn = np.zeros(n + 1)
                nn[n + 1 - len(num):] = num / den[0]
                rem = nn[1:] - nn[0] * md[1:] if len(num) == len(den) else nn[1:]
                Cb[i, :] = np.ldexp(rem, e)
            blocks.append((Ab, j, Cb))
    N = sum(b[0].shape[0] for b in blocks)
    A = np.zeros((N, N))
    B = np.zeros((N, m))
    C = np.zeros((p, N))
    k = 0
    for Ab, j, Cb in blocks:
        n = Ab.shape[0]
        A[k:k + n, k:k + n] = Ab
        B[k, j] = 1.0
        C[:, k:k + n] = Cb
        k += n
    for M in (A, B, C):
        if not np.all(np.isfinite(M)):
            raise ModelError("coefficients out of floating-point range after scaling", "entries")
    return A, B, C, D


def _count_states(E) -> int:
    return sum(len(md) - 1 for j in range(len(E[0])) for md, _ in _groups([row[j] for row in E]))


def _check_tol(tol) -> float:
    if tol is None:
        return DEFAULT_TOL
    t = float(tol)
    if not (np.isfinite(t) and 0 <= t < 1):
        raise ModelError(f"must be a relative tolerance in [0, 1), got {tol!r}", "tol")
    return t


# ------------------------------------------------------------------- public
_METHODS = ("modal", "staircase")


def _check_grid(A: np.ndarray) -> np.ndarray:
    """Angular frequencies (scaled time) at which a reduction is checked.

    The pole magnitudes and damped frequencies of ``A`` (where a wrongly
    dropped mode shows most), and 8 points per decade from a hundredth of the
    smallest to a hundred times the largest pole magnitude.
    """
    lam = np.linalg.eigvals(A) if A.shape[0] else np.zeros(0)
    mags = np.abs(lam)
    nz = mags[mags > 0]
    lo, hi = (float(nz.min()), float(nz.max())) if nz.size else (1.0, 1.0)
    grid = np.logspace(np.log10(lo) - 2, np.log10(hi) + 2, int(8 * (np.log10(hi / lo) + 4)) + 1)
    special = np.concatenate([mags, np.abs(lam.imag)]) * (1 + 1e-3)  # beside, not on, an undamped pole
    return np.unique(np.concatenate([grid, special[special > 0]]))


def _response(A, B, C, D, w) -> np.ndarray:
    ss = StateSpace(A, B, C, D)
    try:
        return ss(1j * w)
    except AnalysisError:  # a grid point on an undamped pole: skip it
        out = []
        for x in w:
            try:
                out.append(ss(np.array([1j * x]))[0])
            except AnalysisError:
                out.append(np.full(D.shape, np.nan, dtype=complex))
        return np.array(out)


def _deviation(full, red, D, w) -> float:
    """Largest error of ``red`` against ``full`` on ``w``, per entry relative to the entry's peak."""
    G0 = _response(*full, D, w)
    G1 = _response(*red, D, w)
    ok = np.all(np.isfinite(G0), axis=(1, 2)) & np.all(np.isfinite(G1), axis=(1, 2))
    G0, G1 = G0[ok], G1[ok]
    if not G0.size:
        return 0.0
    peak = np.max(np.abs(G0), axis=0)
    floor = max(float(np.max(peak)), np.finfo(float).tiny)
    return float(np.max(np.abs(G1 - G0) / np.where(peak > 0, peak, floor)))


def _minreal_t(A, B, C, D, tol: float, method: str, who: str = "realize"):
    """Balance (exact), reduce and check the reduction, in scaled time.

    The reduced system is compared with the unreduced one on :func:`_check_grid`
    (the check is a few dozen small linear solves).  If the modal reduction
    with the rounding-level rule deviates by more than ``_VERIFY_TOL`` it is
    redone with ``tol`` alone and then with nothing dropped but exact zeros;
    if none passes, :class:`AnalysisError` is raised.
    """
    A, B, C, _ = balance(A, B, C)
    if A.shape[0] == 0:
        return A, B, C, {"clusters": [], "kept": np.inf, "dropped": 0.0, "deviation": 0.0}
    w = _check_grid(A)
    full = (A, B, C)
    if method == "staircase":
        Ar, Br, Cr, info = reduce_staircase(A, B, C, tol)
        info["deviation"] = _deviation(full, (Ar, Br, Cr), D, w)
        return Ar, Br, Cr, info
    tried = []
    for rule, (t, nf) in (("default", (tol, NOISE_FACTOR_DEFAULT)), ("tol only", (tol, 0.0)), ("exact only", (0.0, 0.0))):
        Ar, Br, Cr, info = reduce_modal(A, B, C, D, t, nf)
        dev = _deviation(full, (Ar, Br, Cr), D, w)
        tried.append(f"{rule}: n = {Ar.shape[0]}, deviation {dev:.1e}")
        if dev <= max(_VERIFY_TOL, 100 * tol):  # a larger tol asks for a coarser result
            info.update(deviation=dev, rule=rule)
            return Ar, Br, Cr, info
    raise AnalysisError(
        "no reduced realisation reproduces the transfer matrix to "
        f"{_VERIFY_TOL:g} relative ({'; '.join(tried)}); the poles are too widely spread for "
        "double precision here; minimal=False gives the canonical (non-minimal) form",
        who,
    )


def minreal(ss: StateSpace, tol: float | None = None, *, method: str = "modal") -> StateSpace:
    """Minimal (controllable and observable) part of a state-space system.

    Parameters
    ----------
    ss : StateSpace
    tol : float, optional
        Relative tolerance, default :data:`DEFAULT_TOL`.  With
        ``method="modal"`` a Hankel direction of an eigenvalue cluster is
        dropped when its gain is at most ``tol`` times the largest gain, or
        when it is at the rounding level; with ``method="staircase"`` a
        singular value of a staircase block counts as zero when at most
        ``tol * ||A||_F`` (``B`` columns and ``C`` rows scaled to ``||A||_F``).
        See the module docstring.
    method : {"modal", "staircase"}
        ``"modal"`` (default): local decisions per eigenvalue cluster, checked
        against the unreduced system on a frequency grid.
        ``"staircase"``: the orthogonal Kalman staircases (SLICOT ``TB01PD``
        style), unchecked; it can keep non-minimal states when a long Krylov
        chain amplifies rounding (the module docstring has an example).

    Returns
    -------
    StateSpace
        The same transfer matrix with the uncontrollable and unobservable
        states removed; ``info`` holds the decisions and the checked
        ``deviation``.

    Raises
    ------
    AnalysisError
        If no reduction reproduces ``ss`` to ``1e-8`` (pole magnitudes spread
        over more than about five decades).
    """
    if not isinstance(ss, StateSpace):
        raise ModelError(f"expected a StateSpace, got {type(ss).__name__}", "ss")
    if method not in _METHODS:
        raise ModelError(f"must be one of {_METHODS}, got {method!r}", "method")
    tol = _check_tol(tol)
    rho = _eig_scale(ss.A)
    A, B, C, info = _minreal_t(
        np.array(ss.A) / rho, np.array(ss.B) / rho, np.array(ss.C), np.array(ss.D), tol, method, "minreal"
    )
    info = dict(info, rho=rho, method=method)
    return StateSpace(rho * A, rho * B, C, ss.D, info=info)


def _eig_scale(A: np.ndarray) -> float:
    """Power of two nearest the geometric mean of the non-zero eigenvalue magnitudes."""
    if A.shape[0] == 0:
        return 1.0
    lam = np.abs(np.linalg.eigvals(A))
    lam = lam[lam > _EPS * max(float(np.linalg.norm(A)), np.finfo(float).tiny)]
    if not lam.size:
        return 1.0
    return float(2.0 ** int(np.round(np.mean(np.log2(lam)))))


def realize(entries, *, minimal: bool = True, tol: float | None = None, method: str = "modal") -> StateSpace:
    """State-space realisation of a matrix of delay-free transfer functions.

    Parameters
    ----------
    entries : TFMatrix or sequence of sequences
        ``p x m`` entries, anything :class:`~strongarm.lti.TFMatrix` accepts;
        each must be delay-free and proper.  Entries may have different
        denominators; entries of a column (or row) whose denominators are equal
        up to a constant share their states.
    minimal : bool
        Reduce to a minimal (controllable and observable) realisation
        (default).  ``False`` returns the stacked canonical form, balanced.
    tol : float, optional
        Relative tolerance of the reduction, default :data:`DEFAULT_TOL`
        (see :func:`minreal` and the module docstring).
    method : {"modal", "staircase"}
        Reduction method, see :func:`minreal`.

    Returns
    -------
    StateSpace
        ``G(s) = D + C (s I - A)^-1 B`` equal to ``entries`` on the imaginary
        axis to about ``1e-10`` of each entry's peak; ``A`` block diagonal
        (one block per eigenvalue cluster), states balanced by a power-of-two
        diagonal similarity, exact integrators kept exact.  ``info`` records
        the time scale ``rho``, the canonical form, the size of the canonical
        realisation, the reduction decisions and the checked ``deviation``.

    Raises
    ------
    ModelError
        ``entries[i,j]: transfer function must be proper ...`` for an improper
        entry; also for a zero denominator or non-finite coefficients.
    NotSupportedError
        ``realize: delays must be cut into delay channels first`` for an entry
        with delays.
    AnalysisError
        If no reduction reproduces the entries to ``1e-8`` (see :func:`minreal`).

    Examples
    --------
    >>> from strongarm.config import load_example, build_system
    >>> sys = build_system(load_example("kazerooni_part2"))
    >>> ins, outs = ["u_h", "f_ext"], ["y_e", "f_eh", "f_en", "u_e"]
    >>> ss = realize([[sys.closed_loop(o, i) for i in ins] for o in outs])
    >>> ss.n          # Delta has degree 6; the integrator is seen by y_e
    6
    """
    tol = _check_tol(tol)
    if method not in _METHODS:
        raise ModelError(f"must be one of {_METHODS}, got {method!r}", "method")
    E = _as_entries(entries)
    p, m = len(E), len(E[0])
    rho = _time_scale(E)
    Et = [[E[i][j] for i in range(p)] for j in range(m)]
    by_rows = _count_states(Et) < _count_states(E)
    # realise G (or, by rows, G^T) in controller form; reduce and balance it;
    # a realisation of G^T transposes into one of G (observer form)
    A, B, C, D = _controller_form(Et if by_rows else E, rho)
    info = {"rho": rho, "form": "rows" if by_rows else "columns", "canonical_n": A.shape[0], "method": method}
    if minimal:
        A, B, C, red = _minreal_t(A, B, C, D, tol, method)
        info.update(red)
    A, B, C, _ = balance(A, B, C)
    if by_rows:
        A, B, C, D = A.T, C.T, B.T, D.T
    return StateSpace(rho * A, rho * B, C, D, info=info)
