"""Two independent delays: crossing curves, directions, the stable region."""

import math

import numpy as np
import pytest

from strongarm.analysis.delays import rightmost_roots, single_delay, stability_grid, two_delay_map, two_delay_sweep
from strongarm.delay import QPoly
from strongarm.errors import ModelError, NotSupportedError

s = QPoly([1.0, 0.0])
d1, d2 = QPoly.delay("d1"), QPoly.delay("d2")

PARAMS = dict(KA=125.0, Kd=65.0, Kp=45.0, J=0.1, B=0.89, K=4.0, Gp=2.0, Gv=0.3, E=920.0, la=0.35, M=23.4, Kf=0.0)


def gadi(**kw):
    p = dict(PARAMS, **kw)
    fad = p["M"] * s * s + (p["Kd"] + p["Kf"]) * s + p["Kp"] + p["KA"] * p["E"]
    arm = p["J"] * s * s + (p["B"] + p["K"] * p["Gv"] * d2) * s + p["K"] * (1 + p["Gp"] * d1) + p["E"] * p["la"] ** 2
    return fad * arm - p["KA"] * p["E"] ** 2 * p["la"] ** 2


def rhp(P, a, b):
    rr = rightmost_roots(P, {"d1": a, "d2": b}, count=1, verify=False)
    return sum(1 for z in rr.all_roots if z.real > rr.margin)


def dist_to_other_curves(m, i, p):
    best = np.inf
    for j, c in enumerate(m.curves):
        if j != i:
            best = min(best, np.min(np.hypot(c.points[:, 0] - p[0], c.points[:, 1] - p[1])))
    return best


# --------------------------------------------------------------------------- closed form
HH = dict(a=0.5, b=2.0, c=1.0)  # x' = -a x - b x(t - d1) - c x(t - d2)


def hale_huang_curves(a, b, c, w):
    """Closed form: b z1 + c z2 = -(jw + a), |z1| = |z2| = 1 (circle intersection)."""
    q = -(1j * w + a)
    # b z1 = q - c z2 -> |q - c z2| = b : z2 on the unit circle with that property
    r = abs(q)
    cosg = (r * r + c * c - b * b) / (2 * r * c)
    g = np.arccos(np.clip(cosg, -1, 1))
    out = []
    for sg in (+1, -1):
        z2 = np.exp(1j * (np.angle(q) + sg * g))
        z1 = (q - c * z2) / b
        out.append(((-np.angle(z1)) % (2 * np.pi) / w, (-np.angle(z2)) % (2 * np.pi) / w))
    return out


def test_hale_huang_curves_match_the_closed_form():
    a, b, c = HH["a"], HH["b"], HH["c"]
    P = s + a + b * d1 + c * d2
    m = two_delay_map(P, d1_max=8.0, d2_max=8.0)
    # Omega: |b - c| <= |jw + a| <= b + c
    (lo, hi), = m.crossing_set_rad_s
    assert lo == pytest.approx(math.sqrt((b - c) ** 2 - a * a), rel=1e-12)
    assert hi == pytest.approx(math.sqrt((b + c) ** 2 - a * a), rel=1e-12)
    n = 0
    for cv in m.curves:
        assert len(cv.points) >= 500
        for p1, p2, w in cv.points[::25]:
            sols = hale_huang_curves(a, b, c, w)
            per = 2 * np.pi / w
            ok = False
            for q1, q2 in sols:
                e1 = (p1 - q1) / per
                e2 = (p2 - q2) / per
                if abs(e1 - round(e1)) < 1e-9 and abs(e2 - round(e2)) < 1e-9:
                    ok = True
            assert ok, (p1, p2, w)
            n += 1
    assert n > 50
    # on the axes the curves meet the single-delay crossings (d2 = 0: s + a + c + b e^{-s d1})
    r1 = single_delay(s + (a + c) + b * QPoly.delay("t"), horizon_s=8.0)
    r2 = single_delay(s + (a + b) + c * QPoly.delay("t"), horizon_s=8.0)
    hits1 = sorted(p[0] for cv in m.curves for p in cv.points[[0, -1]] if abs(p[1]) < 1e-12)
    hits2 = sorted(p[1] for cv in m.curves for p in cv.points[[0, -1]] if abs(p[0]) < 1e-12)
    np.testing.assert_allclose(hits1, [sw.delay_s for sw in r1.switches], rtol=1e-9)
    assert r2.switches == () and hits2 == []  # a + b > c: d2 alone never destabilises


def test_both_sides_of_every_curve_by_rightmost_roots():
    for P, box in ((s + 0.5 + 2.0 * d1 + 1.0 * d2, (8.0, 8.0)), (gadi(), (1.0, 0.5))):
        m = two_delay_map(P, d1_max=box[0], d2_max=box[1])
        assert m.stable_at_origin
        eps = 2e-3 * math.hypot(*box)
        checked = 0
        for i, cv in enumerate(m.curves):
            for j in np.linspace(20, len(cv.points) - 21, 4).astype(int):
                p, nrm = cv.points[j, :2], cv.normals[j]
                if dist_to_other_curves(m, i, p) < 4 * eps:
                    continue
                lo, hi = p - eps * nrm, p + eps * nrm
                if np.any(lo < 0) or np.any(hi < 0) or lo[0] > box[0] or hi[0] > box[0] or lo[1] > box[1] or hi[1] > box[1]:
                    continue
                n_lo, n_hi = rhp(P, *lo), rhp(P, *hi)
                assert n_hi == n_lo + 2, (i, p)  # the normal points to the unstable side
                assert m.unstable_count(*lo) == n_lo and m.unstable_count(*hi) == n_hi
                checked += 1
        assert checked >= 6


def test_every_point_is_on_the_imaginary_axis_crossing():
    P = gadi()
    m = two_delay_map(P, d1_max=1.0, d2_max=0.5)
    scale = abs(P.terms[(0, 0)][-1])
    for cv in m.curves:
        assert len(cv.points) >= 500 and cv.unstable_side in (-1, 1)
        assert np.all((cv.points[:, 0] >= 0) & (cv.points[:, 0] <= 1.0) & (cv.points[:, 1] >= 0) & (cv.points[:, 1] <= 0.5))
        lo, hi = cv.interval_rad_s
        assert np.all((cv.points[:, 2] >= lo * (1 - 1e-12)) & (cv.points[:, 2] <= hi * (1 + 1e-12)))
        v = [P.evaluate(1j * w, {"d1": a, "d2": b}) for a, b, w in cv.points[::10]]
        assert np.max(np.abs(v)) < 1e-11 * scale
        # uniform in (box-normalised) arc length
        seg = np.hypot(np.diff(cv.points[:, 0]) / 1.0, np.diff(cv.points[:, 1]) / 0.5)
        assert seg.max() <= 1.05 * seg.mean() + 1e-12
    rows = m.rows()
    assert rows.shape == (sum(len(c.points) for c in m.curves), 6)


def test_gadi_map_crosses_the_diagonal_at_the_single_delay_critical_delay():
    P = gadi()
    m = two_delay_map(P, d1_max=1.0, d2_max=0.5)
    dc = single_delay(P).critical_delay_s
    hits = []
    for cv in m.curves:
        f = cv.points[:, 0] - cv.points[:, 1]
        for i in np.flatnonzero(np.diff(np.sign(f)) != 0):
            t = f[i] / (f[i] - f[i + 1])
            hits.append(cv.points[i, 0] + t * (cv.points[i + 1, 0] - cv.points[i, 0]))
    # linear interpolation on the polyline: chord error ~ 2e-6 s at 500 points
    assert min(hits) == pytest.approx(dc, rel=3e-5)
    assert m.stable((1 - 1e-4) * dc, (1 - 1e-4) * dc) and not m.stable((1 + 1e-4) * dc, (1 + 1e-4) * dc)


def test_stable_region_agrees_with_an_independent_grid():
    P = gadi()
    m = two_delay_map(P, d1_max=1.0, d2_max=0.5)
    g = stability_grid(P, np.linspace(0.0, 1.0, 26), np.linspace(0.0, 0.5, 21))
    D1, D2 = np.meshgrid(g.d1_s, g.d2_s, indexing="ij")
    assert np.array_equal(m.stable(D1, D2), g.stable)
    # the shading: exact in d2 on each column, so at the column centres it is the grid's verdict
    rc = m.region
    assert rc.consistent
    cols = rc.d1_s[::16]
    gc = stability_grid(P, cols, np.linspace(0.01, 0.49, 17))
    C1, C2 = np.meshgrid(gc.d1_s, gc.d2_s, indexing="ij")
    assert np.array_equal(rc.stable_at(C1, C2), gc.stable)
    assert np.array_equal(rc.count_at(C1, C2), m.unstable_count(C1, C2))


def test_origin_unstable_is_said():
    P = s - 0.5 + 0.2 * d1 + 0.1 * d2
    m = two_delay_map(P, d1_max=5.0, d2_max=5.0)
    assert not m.stable_at_origin and m.unstable_at_origin == 1
    assert any("origin is not stable (1 root in" in n for n in m.notes)
    assert not np.any(m.stable(np.linspace(0, 5, 7), np.linspace(0, 5, 7)))
    assert not np.any(m.region.stable_mask(rows=50)) and not m.region.stable_intervals()


def test_delay_independent_stability_has_no_curves():
    m = two_delay_map(s + 3.0 + 1.0 * d1 + 1.0 * d2, d1_max=10.0, d2_max=10.0)
    assert m.crossing_set_rad_s == () and m.curves == () and m.stable_at_origin
    assert bool(m.stable(10.0, 10.0)) and any("empty crossing set" in n for n in m.notes)


def test_refused_structures():
    with pytest.raises(NotSupportedError, match=r"exp\(-s \(1 d1 \+ 1 d2\)\)"):
        two_delay_map(s + 1.0 + d1 + d2 + 0.1 * d1 * d2, d1_max=1.0, d2_max=1.0)
    with pytest.raises(NotSupportedError, match=r"2 d1"):
        two_delay_map(s + 1.0 + d1 * d1 + d2, d1_max=1.0, d2_max=1.0)
    with pytest.raises(NotSupportedError, match="besides"):
        two_delay_map(s + 1.0 + d1 + d2 + QPoly.delay("d3"), d1_max=1.0, d2_max=1.0)
    with pytest.raises(NotSupportedError, match="single_delay"):
        two_delay_map(s + 1.0 + d1, d1_max=1.0, d2_max=1.0)
    with pytest.raises(NotSupportedError, match="neutral"):
        two_delay_map(s + 1.0 + 0.5 * s * d1 + d2, d1_max=1.0, d2_max=1.0)
    # a1(j) = 0 where |a2(j)| = |a0(j)|: the line d2 = const crosses for every d1
    with pytest.raises(NotSupportedError, match="whole lines"):
        two_delay_map(s ** 3 + s * s + 2 * s + 1.0 + 0.3 * (s * s + 1.0) * d1 + 1.0 * d2, d1_max=5.0, d2_max=5.0)
    with pytest.raises(ModelError, match="d1_max and d2_max are required"):
        two_delay_map(s + 1.0 + d1 + d2)
    with pytest.raises(ModelError, match="d2_max: must be a positive number"):
        two_delay_map(s + 1.0 + d1 + d2, d1_max=1.0, d2_max=-1.0)


def test_two_delay_sweep_reports_progress():
    calls = []
    sw = two_delay_sweep(lambda KA: gadi(KA=KA), [50.0, 125.0, 200.0], progress=lambda i, n: calls.append(i),
                         d1_max=1.0, d2_max=0.5, points_per_curve=500)
    assert calls == [1, 2, 3] and len(sw.maps) == 3
    assert all(m.stable_at_origin and m.curves for m in sw.maps)
    with pytest.raises(ModelError, match="unknown keyword"):
        two_delay_sweep(lambda KA: gadi(KA=KA), [50.0], dmax=1.0)


# --------------------------------------------------------------------------- P(0) = 0 for all delays
def test_pinned_zero_root_keeps_each_root_with_its_own_tolerance():
    """Regression: removing the pinned root at s = 0 dropped the first tolerance, not the root's.

    The zero-delay polynomial is s (s + 1)(s^2 - 2 eps s + W^2): beside the pinned root a
    real root of magnitude 1 and a pair of magnitude W = 100 whose real part eps = 3e-9 is
    within the on-axis tolerance of the pair (1e-9 |r| = 1e-7) but not of the real root
    (1e-9).  Misaligned, one root of the pair was judged with the real root's tolerance and
    counted as unstable: an odd count for a complex pair.
    """
    from strongarm.analysis.delays import _zero_delay_state

    W, eps = 100.0, 3e-9
    p_zero = s * (s + 1.0) * (s * s - 2 * eps * s + W * W)
    a1 = 2.0 * s + 1.0
    a2 = 0.5 * s * s + 3.0
    P = (p_zero - a1 - a2) + a1 * d1 + a2 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        m = two_delay_map(P, d1_max=1.0, d2_max=1.0, region=False)
    assert m.unstable_at_origin == 0
    assert not m.stable_at_origin
    assert any("P(0) = 0" in n for n in m.notes)

    pz = np.polymul([1.0, 1.0, 0.0], [1.0, -2 * eps, W * W])
    pinned, roots, tol, n_rhp, on_axis = _zero_delay_state(
        [np.polysub(pz, [0.5, 2.0, 4.0]), np.array([2.0, 1.0]), np.array([0.5, 0.0, 3.0])])
    assert pinned and len(roots) == 3 and np.min(np.abs(roots)) > 0.5
    np.testing.assert_array_equal(tol, 1e-9 * np.maximum(np.abs(roots), 1e-3))
    assert n_rhp == 0 and on_axis
    # the same pair clearly unstable counts twice
    pinned, roots, tol, n_rhp, on_axis = _zero_delay_state(
        [np.polymul([1.0, 1.0, 0.0], [1.0, -2e-3, W * W])])
    assert pinned and n_rhp == 2 and not on_axis
