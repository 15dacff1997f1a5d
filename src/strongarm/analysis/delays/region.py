"""Root counts in the ``(d1, d2)`` plane of a two-delay map, and the stable set they give.

The number of roots with ``Re s > 0`` changes only on a stability crossing
curve, by 2 per conjugate pair, up when the curve is crossed along its normal
``grad Re s`` (Gu, Niculescu and Chen 2005, the direction of crossing).  So
the count at any point is the count at the origin plus the signed crossings
of any path from the origin to it.  Two paths are used:

* :func:`path_counts` -- the straight segment from the origin (point queries);
* :func:`column_counts` -- along ``d2 = 0`` to ``(d1, 0)`` and then up the
  vertical line ``d1 = const``: one pass gives the count on every interval of
  ``d2`` between two crossings, exactly (up to the polyline's chord error),
  for each of a set of columns.  This is the shading of the map: a region is
  stable where its count is zero, whether or not it can be seen from the
  origin or is connected to it.

Units: seconds.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

#: Default number of columns of :func:`column_counts`.
COLUMNS = 400


@dataclass(frozen=True, eq=False)
class RegionCounts:
    """Unstable-root counts of a two-delay map on the columns ``d1 = d1_s[j]``.

    Attributes
    ----------
    d1_s : ndarray, shape (n,)
        Column abscissae (s): the centres of ``n`` equal columns of the box.
    width_s : float
        Column width (s); column ``j`` stands for ``[d1_s[j] - width_s / 2, d1_s[j] + width_s / 2]``.
    d2_edges : tuple of ndarray
        For each column, the ``d2`` (s) where it meets a crossing curve, with ``0`` and
        ``d2_max`` added: ascending, ``k_j + 1`` values.
    counts : tuple of ndarray of int
        For each column, the number of roots with ``Re s > 0`` on each of its ``k_j``
        intervals.
    consistent : bool
        No count went negative, and at the top of every column the count equals
        the one along the straight path from the origin (a curve missed or
        doubled, or an inconsistent direction, breaks one of them).
    never_stable : bool
        A root stays on the imaginary axis for all delays: no interval is stable,
        whatever its count.
    """

    d1_s: np.ndarray
    width_s: float
    d2_edges: tuple
    counts: tuple
    consistent: bool
    never_stable: bool = False

    def __reduce__(self):
        # a map's hundreds of small per-column arrays pickle slowly one by one (a sweep's maps come
        # back from its worker processes): send them as two flat arrays and their bounds
        ne = np.fromiter((len(e) for e in self.d2_edges), dtype=np.int64, count=len(self.d2_edges))
        nc = np.fromiter((len(c) for c in self.counts), dtype=np.int64, count=len(self.counts))
        flat_e = np.concatenate(self.d2_edges) if len(ne) else np.zeros(0)
        flat_c = np.concatenate(self.counts) if len(nc) else np.zeros(0, dtype=int)
        return (_region_from_flat, (self.d1_s, self.width_s, flat_e, ne, flat_c, nc, self.consistent,
                                    self.never_stable))

    def count_at(self, d1, d2) -> np.ndarray:
        """Count of the interval of the nearest column that contains ``d2`` (vectorised).

        Exact in ``d2``; sampled in ``d1`` (the column's count stands for its width).
        """
        b1, b2 = np.broadcast_arrays(np.asarray(d1, float), np.asarray(d2, float))
        j = np.clip(np.floor(b1 / self.width_s).astype(int), 0, len(self.d1_s) - 1)
        out = np.empty(b1.shape, dtype=int)
        for idx in np.ndindex(b1.shape):
            e, c = self.d2_edges[j[idx]], self.counts[j[idx]]
            k = int(np.clip(np.searchsorted(e, b2[idx], side="right") - 1, 0, len(c) - 1))
            out[idx] = c[k]
        return out

    def stable_at(self, d1, d2) -> np.ndarray:
        """True where the shading says stable (count zero, see :meth:`count_at`)."""
        if self.never_stable:
            return np.zeros(np.broadcast(np.asarray(d1), np.asarray(d2)).shape, dtype=bool)
        return self.count_at(d1, d2) == 0

    def stable_intervals(self) -> list[tuple[float, float, float]]:
        """Every stable ``(d1, d2_lo, d2_hi)`` (s): the column's intervals with count zero."""
        if self.never_stable:
            return []
        out = []
        for x, e, c in zip(self.d1_s, self.d2_edges, self.counts):
            for k in np.flatnonzero(c == 0):
                out.append((float(x), float(e[k]), float(e[k + 1])))
        return out

    def stable_mask(self, rows: int) -> np.ndarray:
        """Boolean image ``(rows, n)`` of the stable set: row ``i`` at
        ``d2 = (i + 1/2) d2_max / rows``, column ``j`` at ``d1_s[j]`` (for drawing)."""
        n = len(self.d1_s)
        top = self.d2_edges[0][-1] if n else 0.0
        y = (np.arange(rows) + 0.5) * top / rows
        mask = np.zeros((rows, n), dtype=bool)
        if self.never_stable:
            return mask
        for j, (e, c) in enumerate(zip(self.d2_edges, self.counts)):
            k = np.clip(np.searchsorted(e, y, side="right") - 1, 0, len(c) - 1)
            mask[:, j] = c[k] == 0
        return mask


def _split(flat: np.ndarray, sizes) -> list:
    b = np.concatenate([[0], np.cumsum(sizes)]).tolist()
    return [flat[i:j] for i, j in zip(b[:-1], b[1:])]


def _region_from_flat(d1_s, width_s, flat_e, ne, flat_c, nc, consistent, never_stable) -> RegionCounts:
    return RegionCounts(d1_s, width_s, tuple(_split(flat_e, ne)), tuple(_split(flat_c, nc)), consistent,
                        never_stable)


def curve_segments(curves, D1: float, D2: float):
    """Segments ``(A, B, N)`` of the crossing curves for counting (each ``(M, 2)``, s).

    ``N`` is the unit normal ``grad Re s`` of each segment (mean of its ends).
    The open ends of a curve lie on the box; they are extended outward by
    ``1e-9`` of the box diagonal so that a path along the box edge meets them.
    """
    A_, B_, N_ = [], [], []
    ext = 1e-9 * math.hypot(D1, D2)
    for c in curves:
        pts = c.points[:, :2].copy()
        if not c.closed and len(pts) >= 2:
            for end, nb in ((0, 1), (-1, -2)):
                v = pts[end] - pts[nb]
                nv = np.hypot(*v)
                if nv > 0:
                    pts[end] = pts[end] + ext * v / nv
        nrm = c.normals
        A_.append(pts[:-1])
        B_.append(pts[1:])
        nm_ = nrm[:-1] + nrm[1:]
        nm_ /= np.maximum(np.linalg.norm(nm_, axis=1, keepdims=True), 1e-300)
        N_.append(nm_)
    if not A_:
        return ()
    return np.vstack(A_), np.vstack(B_), np.vstack(N_)


#: Pairs (point, segment) :func:`path_counts` tests per pass (memory bound).
PAIRS_PER_PASS = 65_536
#: Angular margin (rad) of the candidate filter of :func:`path_counts`: far above the rounding of a
#: side test (about 1e-16 rad), so every pair the exact test can count is a candidate.
_ANGLE_MARGIN = 1e-9


def _angle_spans(A, Bv):
    """Polar-angle interval ``[lo, hi]`` (rad) that each segment subtends at the origin, and a mask
    of the segments to test against every path (an end at the origin, or a span of a quarter turn or
    more, where the interval would not be reliable)."""
    ta = np.arctan2(A[:, 1], A[:, 0])
    tb = np.arctan2(Bv[:, 1], Bv[:, 0])
    d = tb - ta
    d = np.where(d > np.pi, d - 2 * np.pi, np.where(d <= -np.pi, d + 2 * np.pi, d))
    lo = ta + np.minimum(d, 0.0)
    hi = ta + np.maximum(d, 0.0)
    every = ((A[:, 0] == 0) & (A[:, 1] == 0)) | ((Bv[:, 0] == 0) & (Bv[:, 1] == 0)) | (np.abs(d) >= 0.5 * np.pi)
    every |= (lo < -0.5 * np.pi) | (hi > np.pi)
    return lo - _ANGLE_MARGIN, hi + _ANGLE_MARGIN, every


def path_counts(q: np.ndarray, n0: int, segments) -> np.ndarray:
    """Count at each point of ``q`` ``(M, 2)``: ``n0`` plus the signed crossings (2 per pair)
    of the straight segment from the origin with the curve segments.

    A path at polar angle ``theta`` can only meet a segment whose angular span (seen from the
    origin) contains ``theta``: the points are sorted by angle and each segment is tested, exactly,
    against the points of its span widened by ``1e-9`` rad only (:func:`_angle_spans`), so the cost
    is the number of (point, segment) pairs that can meet, not ``M`` times the segments.
    """
    q = np.asarray(q, dtype=float).reshape(-1, 2)
    out = np.full(q.shape[0], int(n0), dtype=int)
    if not segments or q.shape[0] == 0:
        return out
    A, Bv, N = segments
    # only segments whose bounding box meets that of the paths can be crossed
    lo, hi = np.minimum(q.min(axis=0), 0.0), np.maximum(q.max(axis=0), 0.0)
    near = np.all((np.minimum(A, Bv) <= hi) & (np.maximum(A, Bv) >= lo), axis=1)
    A, Bv, N = A[near], Bv[near], N[near]
    if len(A) == 0:
        return out
    sv = Bv - A
    cross_a = A[:, 0] * sv[:, 1] - A[:, 1] * sv[:, 0]
    # candidate pairs: the points whose angle lies in each segment's span
    th = np.arctan2(q[:, 1], q[:, 0])
    order = np.argsort(th, kind="stable")
    ths = th[order]
    a_lo, a_hi, every = _angle_spans(A, Bv)
    i0 = np.searchsorted(ths, a_lo, side="left")
    i1 = np.searchsorted(ths, a_hi, side="right")
    i0 = np.where(every, 0, i0)
    i1 = np.where(every, len(ths), i1)
    cnt = np.maximum(i1 - i0, 0)
    acc = np.zeros(q.shape[0])
    segs = np.flatnonzero(cnt)
    csum = np.cumsum(cnt[segs])
    start = 0
    while start < len(segs):
        stop = int(np.searchsorted(csum, (csum[start - 1] if start else 0) + PAIRS_PER_PASS, side="right"))
        stop = max(stop, start + 1)
        s = segs[start:stop]
        c = cnt[s]
        sid = np.repeat(s, c)
        off = np.arange(sid.size) - np.repeat(np.cumsum(c) - c, c)
        pid = order[np.repeat(i0[s], c) + off]
        r0, r1 = q[pid, 0], q[pid, 1]
        Ax, Ay, Bx, By = A[sid, 0], A[sid, 1], Bv[sid, 0], Bv[sid, 1]
        # the side of the path's line each end lies on, half-open (>= 0): an end shared by two
        # segments has one side, so a path through a vertex counts the curve once, or not at all
        # where the curve only touches the line
        sa = r0 * Ay - r1 * Ax >= 0
        sb = r0 * By - r1 * Bx >= 0
        den = r0 * sv[sid, 1] - r1 * sv[sid, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = cross_a[sid] / den  # where along the path (0: origin, 1: the point)
        hit = (sa != sb) & (den != 0) & (lam > 0) & (lam <= 1)
        sgn = np.sign(r0[hit] * N[sid[hit], 0] + r1[hit] * N[sid[hit], 1])  # the side each crossing goes to
        acc += np.bincount(pid[hit], weights=sgn, minlength=q.shape[0])
        start = stop
    out += 2 * acc.astype(int)
    return out


def column_counts(n0: int, segments, D1: float, D2: float, columns: int = COLUMNS,
                  never_stable: bool = False) -> RegionCounts:
    """Counts on ``columns`` vertical lines of the box (see the module docstring).

    Each column starts from the count at ``(d1, 0)`` (the path along ``d2 = 0``)
    and adds ``+-2`` at every crossing with a curve on the way up, the sign
    that of the normal's ``d2`` component; its count at ``d2_max`` is checked
    against the straight path from the origin to ``(d1, d2_max)``.
    """
    n = int(columns)
    width = D1 / n
    xs = (np.arange(n) + 0.5) * width
    base = path_counts(np.column_stack([xs, np.zeros(n)]), n0, segments)
    top = path_counts(np.column_stack([xs, np.full(n, D2)]), n0, segments)  # another path: a check
    cols = np.zeros(0, dtype=int)
    ys = np.zeros(0)
    sg = np.zeros(0, dtype=int)
    if segments:
        A, Bv, N = segments
        x0, x1 = np.minimum(A[:, 0], Bv[:, 0]), np.maximum(A[:, 0], Bv[:, 0])
        # the columns each segment spans (half-open in d1: a shared vertex counts once)
        j0 = np.ceil(x0 / width - 0.5).astype(int)
        j1 = np.ceil(x1 / width - 0.5).astype(int)  # first column at or beyond x1
        j0, j1 = np.clip(j0, 0, n), np.clip(j1, 0, n)
        span = np.maximum(j1 - j0, 0)
        seg = np.repeat(np.arange(len(A)), span)
        cols = np.repeat(j0, span) + (np.arange(seg.size) - np.repeat(np.cumsum(span) - span, span))
        x = xs[cols]
        ok = (x0[seg] <= x) & (x < x1[seg])
        seg, cols, x = seg[ok], cols[ok], x[ok]
        t = (x - A[seg, 0]) / (Bv[seg, 0] - A[seg, 0])
        ys = A[seg, 1] + t * (Bv[seg, 1] - A[seg, 1])
        inside = (ys > 0) & (ys < D2)
        seg, cols, ys = seg[inside], cols[inside], ys[inside]
        sg = np.where(N[seg, 1] > 0, 2, -2)
        order = np.lexsort((ys, cols))
        cols, ys, sg = cols[order], ys[order], sg[order]
    # every column at once, in flat arrays: column j holds its k_j crossings (sorted by d2) after a
    # head (the count at d2 = 0) and, for the edges, between 0 and d2_max
    bounds = np.searchsorted(cols, np.arange(n + 1))
    k = np.diff(bounds)
    ar = np.arange(n)
    head = bounds[:-1] + ar  # where column j's head lies in the flat counts
    v = np.empty(cols.size + n, dtype=np.int64)
    v[head] = base
    body = np.ones(v.size, dtype=bool)
    body[head] = False
    v[body] = sg
    F = np.cumsum(v)
    c = F - np.repeat(F[head] - base, k + 1)  # the count on each interval, column by column
    last = head + k
    consistent = not (np.any(c < 0) or np.any(c[last] != top))
    e = np.empty(cols.size + 2 * n)
    eh = bounds[:-1] + 2 * ar
    e[eh] = 0.0
    e[eh + k + 1] = D2
    ebody = np.ones(e.size, dtype=bool)
    ebody[eh] = False
    ebody[eh + k + 1] = False
    e[ebody] = ys
    # merge neighbouring intervals with the same count (a curve met twice at one point)
    change = np.ones(c.size, dtype=bool)
    change[1:] = c[1:] != c[:-1]
    change[head] = True
    keep_c = change
    keep_e = np.ones(e.size, dtype=bool)
    keep_e[ebody] = change[body]
    counts = _split(c[keep_c].astype(int), np.add.reduceat(keep_c, head) if n else [])
    edges = _split(e[keep_e], np.add.reduceat(keep_e, eh) if n else [])
    return RegionCounts(xs, float(width), tuple(edges), tuple(counts), bool(consistent), bool(never_stable))
