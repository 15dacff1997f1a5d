"""The stable region of a two-delay map and root counts in the ``(d1, d2)`` plane."""

from __future__ import annotations

import math

import numpy as np


def _path_crossings(q, A, Bv, N) -> int:
    """Signed count (2 per pair) of crossings of the segment 0 -> q with segments A -> Bv."""
    r = q
    sv = Bv - A
    den = r[0] * sv[:, 1] - r[1] * sv[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = (A[:, 0] * sv[:, 1] - A[:, 1] * sv[:, 0]) / den
        mu = (A[:, 0] * r[1] - A[:, 1] * r[0]) / den
    hit = (den != 0) & (lam > 0) & (lam <= 1) & (mu >= 0) & (mu < 1)
    if not np.any(hit):
        return 0
    sgn = np.sign(N[hit] @ r)
    return int(2 * np.sum(sgn))


def _first_hits(dirs_end, A, Bv):
    """For rays 0 -> dirs_end[i], the first crossing with segments: (lam, seg index) or (inf, -1)."""
    sv = Bv - A
    out_l = np.full(len(dirs_end), np.inf)
    out_j = np.full(len(dirs_end), -1, dtype=int)
    chunk = max(1, 2_000_000 // max(len(A), 1))
    for i0 in range(0, len(dirs_end), chunk):
        r = dirs_end[i0:i0 + chunk]
        den = r[:, None, 0] * sv[None, :, 1] - r[:, None, 1] * sv[None, :, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = (A[None, :, 0] * sv[None, :, 1] - A[None, :, 1] * sv[None, :, 0]) / den
            mu = (A[None, :, 0] * r[:, None, 1] - A[None, :, 1] * r[:, None, 0]) / den
        ok = (den != 0) & (lam > 1e-12) & (lam <= 1) & (mu >= 0) & (mu < 1)
        lam = np.where(ok, lam, np.inf)
        j = np.argmin(lam, axis=1)
        out_l[i0:i0 + chunk] = lam[np.arange(len(r)), j]
        out_j[i0:i0 + chunk] = np.where(np.isfinite(out_l[i0:i0 + chunk]), j, -1)
    return out_l, out_j


def _region_polygon(curves, seg_piece, seg_index, A, Bv, N, D1, D2, n_rays):
    """Visible part of the stable region from the origin; (polygon, star_shaped, notes)."""
    notes = []
    star = True

    def ray_end(phi):
        c, s_ = np.cos(phi), np.sin(phi)
        with np.errstate(divide="ignore"):
            L = np.minimum(np.where(c > 0, D1 / np.maximum(c, 1e-300), np.inf),
                           np.where(s_ > 0, D2 / np.maximum(s_, 1e-300), np.inf))
        return np.stack([L * c, L * s_], axis=-1)

    def hits(phis):
        ends = ray_end(np.asarray(phis, dtype=float))
        lam, j = _first_hits(ends, A, Bv) if len(A) else (np.full(len(ends), np.inf), np.full(len(ends), -1))
        pts = np.where(np.isfinite(lam)[:, None], ends * np.where(np.isfinite(lam), lam, 1.0)[:, None], ends)
        if len(seg_piece) == 0:
            return pts, np.full(len(ends), -1), np.full(len(ends), -1)
        piece = np.where(j >= 0, seg_piece[np.maximum(j, 0)], -1)
        idx = np.where(j >= 0, seg_index[np.maximum(j, 0)], -1)
        if np.any(j >= 0):
            # the first crossing from a stable origin must be destabilizing
            jj = j[j >= 0]
            dirs = ends[j >= 0]
            if np.any(np.sum(N[jj] * dirs, axis=1) < 0):
                notes.append("a first crossing from the origin is stabilizing: inconsistent directions")
        return pts, piece, idx

    def box_edge(p):
        if abs(p[0] - D1) <= 1e-12 * D1:
            return 0
        return 1

    phis = np.linspace(0.0, np.pi / 2, n_rays)
    pts, piece, idx = hits(phis)
    poly = [np.zeros(2)]
    for i in range(n_rays):
        poly.append(pts[i])
        if i == n_rays - 1:
            break
        lo_phi, hi_phi = phis[i], phis[i + 1]
        p_lo, k_lo, j_lo = pts[i], piece[i], idx[i]
        for _guard in range(8):
            p_hi, k_hi, j_hi = pts[i + 1], piece[i + 1], idx[i + 1]
            if k_lo == k_hi and (k_lo < 0 and box_edge(p_lo) == box_edge(p_hi) or k_lo >= 0):
                break
            # localise the change by bisection on the ray angle
            a, b = lo_phi, hi_phi
            pa, ka, ja = p_lo, k_lo, j_lo
            pb, kb, jb = p_hi, k_hi, j_hi
            for _ in range(45):
                mid = 0.5 * (a + b)
                pm, km, jm = hits([mid])
                if km[0] == ka and (ka >= 0 or box_edge(pm[0]) == box_edge(pa)):
                    a, pa, ja = mid, pm[0], jm[0]
                else:
                    b, pb, kb, jb = mid, pm[0], km[0], jm[0]
            if ka < 0 and kb < 0:
                poly.append(np.array([D1, D2]))  # box corner
            else:
                if ka >= 0 and kb >= 0 and np.hypot(*(pa - pb)) > 1e-6 * math.hypot(D1, D2):
                    star = False
                poly.append(pa)
                poly.append(pb)
            if kb == k_hi:
                break
            lo_phi, p_lo, k_lo, j_lo = b, pb, kb, jb
        # vertices of one curve between two hits on it
        k_a, j_a, j_b = piece[i], idx[i], idx[i + 1]
        if k_a >= 0 and k_a == piece[i + 1] and j_a != j_b:
            cp = curves[k_a].points[:, :2]
            seq = range(j_a + 1, j_b + 1) if j_b > j_a else range(j_a, j_b, -1)
            vs = cp[list(seq)]
            ang = np.arctan2(vs[:, 1], vs[:, 0])
            if np.all((ang >= phis[i] - 1e-12) & (ang <= phis[i + 1] + 1e-12)):
                poly.extend(vs)
            else:
                star = False
    poly.append(np.zeros(2))
    P_ = np.array(poly)
    keep = np.concatenate([[True], np.any(np.abs(np.diff(P_, axis=0)) > 0, axis=1)])
    return P_[keep], star, notes

