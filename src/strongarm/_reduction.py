"""Reduction of a state-space realisation to a minimal one (the numerical core of
:mod:`strongarm.realize`; its module docstring states the method, the tolerances and the
rounding-level rule these functions implement).

Two reductions: the staircase (controllability, then observability on the dual, after a
diagonal balancing) and the modal one (a real Schur form block-diagonalised by Sylvester
decoupling into clusters of nearby eigenvalues, each cluster kept or dropped by the gain of
its directions).  Both return ``(A, B, C, info)``; :func:`strongarm.realize.minreal` checks
the result a posteriori against the full realisation.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla
from scipy.linalg import lapack


_EPS = np.finfo(float).eps
_CLUSTER_RTOL = 1e-3  # eigenvalues this close (relative) share a cluster
_NU_FLOOR = 1e-3  # smallest cluster scale, in scaled time (poles ~ 1)
_SPLIT_MAX = 1e3  # largest ||X||_F of a Sylvester decoupling before merging
NOISE_FACTOR_DEFAULT = 30.0  # rounding-level rule, see strongarm.realize's docstring


def _unit_weights(B: np.ndarray, C: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """``B`` with each non-zero column, ``C`` with each non-zero row, scaled to norm ``alpha``."""
    cb = np.linalg.norm(B, axis=0)
    rc = np.linalg.norm(C, axis=1)
    Bw = B * np.where(cb > 0, alpha / np.where(cb > 0, cb, 1.0), 0.0)
    Cw = C * np.where(rc > 0, alpha / np.where(rc > 0, rc, 1.0), 0.0)[:, None]
    return Bw, Cw


def _alpha(A: np.ndarray) -> float:
    a = float(np.linalg.norm(A))
    return a if a > 0 else 1.0


def balance(A, B, C, maxiter: int = 100):
    """Exact power-of-two state scaling equalising rows and columns of ``[[A, B], [C, 0]]``.

    Returns ``(A, B, C, d)`` with ``A <- d^-1 A d``, ``B <- d^-1 B``, ``C <- C d``.
    """
    n = A.shape[0]
    d = np.ones(n)
    if n == 0:
        return A, B, C, d
    A, B, C = A.copy(), B.copy(), C.copy()
    Bw, Cw = _unit_weights(B, C, _alpha(A))
    M = A.copy()
    off = ~np.eye(n, dtype=bool)
    big, small = 2.0**200, 2.0**-200
    for _ in range(maxiter):
        changed = False
        for i in range(n):
            c = np.hypot(np.linalg.norm(M[:, i][off[:, i]]), np.linalg.norm(Cw[:, i]))
            r = np.hypot(np.linalg.norm(M[i, :][off[i, :]]), np.linalg.norm(Bw[i, :]))
            if c == 0 or r == 0:
                continue
            f, s = 1.0, c + r
            while c < r / 2 and f < big:
                f, c, r = f * 2, c * 2, r / 2
            while c >= 2 * r and f > small:
                f, c, r = f / 2, c / 2, r * 2
            if c + r >= 0.95 * s:
                continue
            changed = True
            d[i] *= f
            for X in (M, A):
                X[i, :] /= f
                X[:, i] *= f
            Bw[i, :] /= f
            B[i, :] /= f
            Cw[:, i] *= f
            C[:, i] *= f
        if not changed:
            break
    return A, B, C, d


def _staircase(A: np.ndarray, Bw: np.ndarray, thr: float):
    """Orthogonal controllability staircase of ``(A, Bw)``.

    Returns ``(Q, nc, kept, dropped)``: ``Q^T A Q`` is block upper triangular
    with its leading ``nc x nc`` block the controllable part; ``kept`` is the
    smallest singular value that counted as non-zero, ``dropped`` the largest
    that counted as zero (``inf`` / ``0`` when there was none).
    """
    n = A.shape[0]
    A = A.copy()
    Q = np.eye(n)
    kept, dropped = np.inf, 0.0
    blk = Bw
    start = 0
    while start < n and blk.size:
        U, sv, _ = np.linalg.svd(blk, full_matrices=True)
        r = int(np.sum(sv > thr))
        if r < sv.size:
            dropped = max(dropped, float(sv[r]))
        if r == 0:
            break
        kept = min(kept, float(sv[r - 1]))
        A[start:, :] = U.T @ A[start:, :]
        A[:, start:] = A[:, start:] @ U
        Q[:, start:] = Q[:, start:] @ U
        blk = A[start + r:, start:start + r]
        start += r
    return Q, start, kept, dropped


def reduce_staircase(A, B, C, tol: float):
    """Controllability then observability staircase; returns ``(A, B, C, info)``."""
    info = {}
    for kind in ("controllability", "observability"):
        if A.shape[0] == 0:
            info[kind] = (np.inf, 0.0)
            continue
        alpha = _alpha(A)
        Bw, Cw = _unit_weights(B, C, alpha)
        if kind == "controllability":
            Q, k, kept, dropped = _staircase(A, Bw, tol * alpha)
        else:
            Q, k, kept, dropped = _staircase(A.T, Cw.T, tol * alpha)
        A = (Q.T @ A @ Q)[:k, :k]
        B = (Q.T @ B)[:k, :]
        C = (C @ Q)[:, :k]
        info[kind] = (kept, dropped)
    return A, B, C, info


def _diag_blocks(T: np.ndarray) -> list[tuple[int, int, complex]]:
    """``(start, size, eigenvalue with Im >= 0)`` of the diagonal blocks of a real Schur form."""
    n = T.shape[0]
    out = []
    i = 0
    while i < n:
        if i + 1 < n and T[i + 1, i] != 0.0:
            ev = np.linalg.eigvals(T[i:i + 2, i:i + 2])
            lam = complex(ev[0].real, abs(ev[0].imag))
            out.append((i, 2, lam))
            i += 2
        else:
            out.append((i, 1, complex(T[i, i], 0.0)))
            i += 1
    return out


def _cluster_labels(lams: list[complex]) -> list[int]:
    """Single-linkage clusters of eigenvalues closer than ``_CLUSTER_RTOL`` (relative)."""
    k = len(lams)
    parent = list(range(k))

    def find(a):
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a in range(k):
        for b in range(a + 1, k):
            scale = max(abs(lams[a]), abs(lams[b]), _NU_FLOOR)
            if abs(lams[a] - lams[b]) <= _CLUSTER_RTOL * scale:
                parent[find(a)] = find(b)
    roots = {}
    return [roots.setdefault(find(a), len(roots)) for a in range(k)]


def _block_diagonalize(A: np.ndarray):
    """``A = V diag(A_1, ..., A_K) W`` with ``W V = I``, one block per eigenvalue cluster.

    Real Schur form, clusters made contiguous by ``dtrsen`` (orthogonal), then
    decoupled by Sylvester equations ``T11 X - X T22 = -T12`` (``dtrsyl``).  A
    split whose ``||X||_F`` exceeds ``_SPLIT_MAX`` is refused and the two
    clusters are merged, so the non-orthogonal part of ``V`` stays well
    conditioned (the rounding it adds is at most about ``_SPLIT_MAX * eps``
    relative per split).
    """
    n = A.shape[0]
    T, Z, k0 = _schur_exact_zeros(A)
    blocks = _diag_blocks(T)
    labels = _cluster_labels([b[2] for b in blocks])
    # the cluster holding the exact zeros first (it never moves), then by
    # decreasing magnitude (fast modes first)
    mags: dict[int, float] = {}
    for (_, _, lam), lab in zip(blocks, labels):
        mags[lab] = max(mags.get(lab, 0.0), abs(lam))
    zero_lab = labels[0] if k0 else None
    rank = {
        lab: r
        for r, lab in enumerate(sorted(mags, key=lambda lab: (lab != zero_lab, -mags[lab])))
    }
    pos = np.empty(n, dtype=int)  # cluster label of every position on the diagonal
    for (i0, size, _), lab in zip(blocks, labels):
        pos[i0:i0 + size] = rank[lab]
    K = len(rank)
    edges = [0]
    for k in range(K - 1):
        select = (pos <= k).astype(np.int32)
        T2, Z2, *_, m, _s, _sep, info = lapack.dtrsen(select, T, Z, job="N")
        if info != 0 or m != int(select.sum()) or (m < n and T2[m, m - 1] != 0.0):
            break  # eigenvalues too close to swap: the rest stays one cluster
        T, Z = T2, Z2
        pos = np.concatenate([pos[select == 1], pos[select == 0]])
        edges.append(m)
    edges.append(n)
    # Sylvester decoupling
    V = Z.copy()
    W = Z.T.copy()
    k = 0
    while k < len(edges) - 2:
        a, b = edges[k], edges[k + 1]
        T11, T22, T12 = T[a:b, a:b], T[b:, b:], T[a:b, b:]
        X, scale, info = lapack.dtrsyl(T11, T22, -T12, isgn=-1)
        if info != 0 or scale != 1.0 or not np.all(np.isfinite(X)) or np.linalg.norm(X) > _SPLIT_MAX:
            del edges[k + 1]  # merge with the next cluster and retry
            continue
        T[a:b, b:] = 0.0
        V[:, b:] += V[:, a:b] @ X
        W[a:b, :] -= X @ W[b:, :]
        k += 1
    nilpotent = bool(k0) and edges[1] == k0
    return T, V, W, edges, nilpotent


def _schur_exact_zeros(A: np.ndarray):
    """Real Schur form ``A = Z T Z^T`` that keeps exact integrators exact.

    States whose column of ``A`` is exactly zero (once the states already
    taken are removed) are moved to the front; they span an invariant
    subspace on which ``A`` is exactly nilpotent (a factor ``s^k`` of a
    denominator in controller form gives ``k`` of them), so ``T`` starts with
    a strictly upper triangular ``k0 x k0`` block of exact zeros on its
    diagonal.  Only the rest goes through the Schur algorithm.  Returns
    ``(T, Z, k0)``.
    """
    n = A.shape[0]
    front: list[int] = []
    rest = list(range(n))
    found = True
    while found:
        found = False
        for j in rest:
            if not np.any(A[rest, j]):
                front.append(j)
                rest.remove(j)
                found = True
                break
    k0 = len(front)
    perm = np.array(front + rest, dtype=int)
    Ap = A[np.ix_(perm, perm)]
    Z = np.eye(n)[:, perm]
    T = Ap.copy()
    if k0 < n:
        T22, Z22 = sla.schur(Ap[k0:, k0:], output="real")
        T[k0:, k0:] = T22
        T[:k0, k0:] = Ap[:k0, k0:] @ Z22
        Z[:, k0:] = Z[:, k0:] @ Z22
    T[k0:, :k0] = 0.0
    return T, Z, k0


def reduce_modal(A, B, C, D, tol: float, noise_factor: float = NOISE_FACTOR_DEFAULT):
    """Minimal part of ``(A, B, C)`` by local Hankel decisions per eigenvalue cluster.

    Returns ``(A, B, C, info)`` with ``A`` block diagonal, one block per kept
    cluster.  See the module docstring for the method and the scale of ``tol``.
    """
    n, m = B.shape
    p = C.shape[0]
    if n == 0:
        return A, B, C, {"clusters": [], "kept": np.inf, "dropped": 0.0}
    T, V, W, edges, nilpotent = _block_diagonalize(A)
    Bm, Cm = W @ B, C @ V
    parts = []
    for a, b in zip(edges[:-1], edges[1:]):
        Ak, Bk, Ck = T[a:b, a:b], Bm[a:b], Cm[:, a:b]
        c = b - a
        exact0 = nilpotent and a == 0
        ev = np.zeros(c, dtype=complex) if exact0 else np.linalg.eigvals(Ak).astype(complex)
        mu = float(ev.real.mean())
        nu = max(float(np.max(np.abs(ev))), _NU_FLOOR)
        N = (Ak - mu * np.eye(c)) / nu  # Laurent expansion about mu, at the cluster's own scale
        R, O = [Bk], [Ck]
        for _ in range(c - 1):
            R.append(N @ R[-1])
            O.append(O[-1] @ N)
        parts.append({"span": (a, b), "R": np.hstack(R), "O": np.vstack(O), "nu": nu, "poles": ev, "exact0": exact0})
    # weights that make every output and every input count alike (units do not matter)
    wout = np.zeros(p)
    for q in parts:
        H = q["O"] @ q["R"]
        for i in range(p):
            wout[i] = max(wout[i], np.linalg.norm(H[i::p]) / q["nu"])
    wout = np.maximum(wout, np.linalg.norm(D, axis=1))  # an output's size includes its feedthrough
    wout = np.where(wout > 0, wout, 1.0)
    win = np.zeros(m)
    for q in parts:
        q["O"] = q["O"] / np.tile(wout, q["O"].shape[0] // p)[:, None]
        H = q["O"] @ q["R"]
        for j in range(m):
            win[j] = max(win[j], np.linalg.norm(H[:, j::m]) / q["nu"])
    win = np.maximum(win, np.linalg.norm(D / wout[:, None], axis=0))
    win = np.where(win > 0, win, 1.0)
    ref = float(np.linalg.norm(D / wout[:, None] / win[None, :], 2))
    normA = float(np.linalg.norm(A, 2))
    Bw = B / win[None, :]
    Cw = C / wout[:, None]
    nB, nC = float(np.linalg.norm(Bw, 2)), float(np.linalg.norm(Cw, 2))
    for q in parts:
        a, b = q["span"]
        q["R"] = q["R"] / np.tile(win, q["R"].shape[1] // m)[None, :]
        q["svd"] = np.linalg.svd(q["O"] @ q["R"])
        if q["svd"][1].size:
            ref = max(ref, q["svd"][1][0] / q["nu"])
        # rounding level of this cluster's Hankel values: backward errors of
        # size eps ||A|| in the decomposition, seen at the cluster's scale nu,
        # acting on the cluster's share of the input and output maps
        scale = nC * np.linalg.norm(V[:, a:b], 2) * np.linalg.norm(W[a:b, :], 2) * nB
        q["noise"] = _EPS * max(normA / q["nu"], 1.0) * scale
    kept_min, dropped_max = np.inf, 0.0
    clusters, As, Bs, Cs = [], [], [], []
    for q in parts:
        U, sv, Vt = q["svd"]
        a, b = q["span"]
        c = b - a
        Ak, Bk, Ck = T[a:b, a:b], Bm[a:b], Cm[:, a:b]
        g = sv / (q["nu"] * ref) if ref > 0 else np.zeros_like(sv)
        r = int(np.sum((g > tol) & (sv > noise_factor * q["noise"])))
        if r < g.size:
            dropped_max = max(dropped_max, float(g[r]))
        if r:
            kept_min = min(kept_min, float(g[r - 1]))
        over_noise = sv / q["noise"] if q["noise"] > 0 else np.where(sv > 0, np.inf, 0.0)
        clusters.append({"poles": q["poles"], "size": c, "kept": r, "gains": g, "noise": over_noise})
        if r == 0:
            continue
        if r < c:
            # oblique projection onto the kept Hankel directions: Lr @ Rr = I
            root = np.sqrt(sv[:r])
            Rr = (q["R"] @ Vt[:r].T) / root
            Lr = (U[:, :r].T @ q["O"]) / root[:, None]
            Ak, Bk, Ck = Lr @ Ak @ Rr, Lr @ Bk, Ck @ Rr
            if q["exact0"] and Ak.any():
                # exact integrators stay exact: the projection of a nilpotent
                # block is nilpotent up to rounding; restore it in Schur coordinates
                S, Q = sla.schur(Ak, output="real")
                Ak, Bk, Ck = np.triu(S, 1), Q.T @ Bk, Ck @ Q
        As.append(Ak)
        Bs.append(Bk)
        Cs.append(Ck)
    k = sum(x.shape[0] for x in As)
    Ar = np.zeros((k, k))
    i = 0
    for x in As:
        Ar[i:i + x.shape[0], i:i + x.shape[0]] = x
        i += x.shape[0]
    Br = np.vstack(Bs) if Bs else np.zeros((0, m))
    Cr = np.hstack(Cs) if Cs else np.zeros((p, 0))
    info = {"clusters": clusters, "kept": kept_min, "dropped": dropped_max, "transform_cond": float(np.linalg.cond(V))}
    return Ar, Br, Cr, info
