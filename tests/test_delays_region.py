"""The shaded stable set of a two-delay map: what the root counts say, checked spectrally.

Regression (issue 12 item 3): behind an instability island the old shading (the part of the
stable region visible from the origin) left white wedges bounded by rays from the origin;
``(d1, d2) = (0.05, 0.08)`` was white but stable.  The config is the issue's servo-reflex elbow
(transfer-function extender, lifted mass) with a static ``H1`` and a stiffer arm (K = 30), whose
map over ``[0, 0.1] s^2`` has closed unstable islands.
"""

import numpy as np
import pytest

from strongarm.analysis.delays import rightmost_roots, two_delay_map
from strongarm.config import build_system, load_config
from strongarm.delay import QPoly

from elbow import elbow_toml

ELBOW = elbow_toml(K=30.0, H1=(0.3,), H1_den=(1.0,),
                   title="Elbow assist: DC motor velocity loop, servo-reflex arm (islands)")

BOX = 0.1


@pytest.fixture(scope="module")
def island(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "elbow.toml"
    path.write_text(ELBOW)
    P = build_system(load_config(path)).force_characteristic
    return P, two_delay_map(P, d1_max=BOX, d2_max=BOX)


def spectral_stable(P, a, b):
    return bool(rightmost_roots(P, {"d1": float(a), "d2": float(b)}, count=1, verify=False).stable)


def far_from_curves(m, p, dist):
    pts = np.vstack([c.points[:, :2] for c in m.curves])
    return np.min(np.hypot(pts[:, 0] - p[0], pts[:, 1] - p[1])) > dist


def test_the_map_has_islands_and_the_issue_point_is_shaded_stable(island):
    P, m = island
    assert m.stable_at_origin and any(c.closed for c in m.curves)
    rr = rightmost_roots(P, {"d1": 0.05, "d2": 0.08})
    assert rr.stable and rr.rightmost.real < 0
    assert bool(m.region.stable_at(0.05, 0.08)) and bool(m.stable(0.05, 0.08))
    assert m.region.consistent
    assert any("columns" in n for n in m.notes)  # says how the shading was sampled


def test_shading_agrees_with_the_spectral_method_at_random_points_and_behind_islands(island):
    P, m = island
    rng = np.random.default_rng(12)
    pts = list(rng.uniform(0.0, BOX, size=(40, 2)))
    # inside each closed island (its centroid) and right behind it as seen from the origin
    for c in m.curves:
        if c.closed:
            g = c.points[:, :2].mean(axis=0)
            pts.append(g)
            far = c.points[np.argmax(c.points[:, 0] + c.points[:, 1]), :2]
            pts.append(np.minimum(far * 1.08, BOX * 0.999))
    pts.append(np.array([0.05, 0.08]))
    checked = behind = unstable = 0
    for p in pts:
        if not far_from_curves(m, p, 4 * m.region.width_s):
            continue
        want = spectral_stable(P, *p)
        assert bool(m.region.stable_at(*p)) == want, f"shading wrong at {p}"
        assert bool(m.stable(*p)) == want, f"point query wrong at {p}"
        checked += 1
        unstable += not want
        # behind an island: the straight path from the origin crosses a curve twice or more
        behind += want and p[0] > 0.04 and p[1] > 0.04
    assert checked >= 35 and unstable >= 3 and behind >= 5


def test_every_stable_region_is_shaded_not_only_the_one_seen_from_the_origin(island):
    _P, m = island
    ivs = m.region.stable_intervals()
    # a column far right has stable intervals above and below each island row
    j = len(m.region.d1_s) * 9 // 10
    col = [iv for iv in ivs if iv[0] == m.region.d1_s[j]]
    assert len(col) >= 3
    mask = m.region.stable_mask(rows=200)
    assert 0.7 < mask.mean() < 0.99


def test_a_root_pinned_at_zero_is_never_stable_in_the_map():
    """P(0) = 0 for every delay: the counts exclude the pinned root, the verdict must not."""
    s = QPoly([1.0, 0.0])
    d1, d2 = QPoly.delay("d1"), QPoly.delay("d2")
    a1 = 2.0 * s + 1.0
    a2 = 0.5 * s * s + 3.0
    P = (s * (s + 1.0) * (s * s + 0.2 * s + 4.0) - a1 - a2) + a1 * d1 + a2 * d2
    with np.errstate(divide="ignore", invalid="ignore"):
        m = two_delay_map(P, d1_max=1.0, d2_max=1.0)
    assert m.zero_root_pinned and not m.stable_at_origin
    grid = np.linspace(0.0, 1.0, 6)
    assert not np.any(m.stable(*np.meshgrid(grid, grid)))
    assert not np.any(m.region.stable_mask(rows=20))
