"""The fast two-delay map code (issue 11, the Fig. 5 sweep) gives the answers of the code before it.

* root counts: :func:`path_counts` (a candidate filter by polar angle) and :func:`column_counts`
  (flat arrays) against the dense versions they replace (every point with every segment, one
  column at a time; written out below), identical, on the Gadi maps and on a map with islands;
* the box ends: the 32-way search (nine passes) against 45 halvings one at a time;
* whole maps against ``tests/data/fig5_golden.json``, written by the code before issue 11
  (``tests/data/fig5_golden.py``): the same curves to 1e-6 relative (the curve ends at the ends of
  the crossing set, where the triangle degenerates, are conditioned like ``sqrt(eps)``: the two
  codes differ there by about 6e-8), the same counts on every column;
* the sweep (serial and on the process pool, where the maps are pickled) against one
  ``two_delay_map`` per value.
"""

import json
import math
import pickle
from pathlib import Path

import numpy as np
import pytest

from strongarm.analysis import delay_study as DS
from strongarm.analysis.delays import two_delay_map
from strongarm.analysis.delays import two as T
from strongarm.analysis.delays.region import column_counts, path_counts
from strongarm.config import build_system, load_config, load_example
from strongarm.executors import PoolExecutor, SerialExecutor

from elbow import elbow_toml

GOLDEN = json.loads((Path(__file__).parent / "data" / "fig5_golden.json").read_text())
CFG = load_example("gadi2013")


def gadi_q(ka):
    return build_system(CFG.with_value("controller.KA", float(ka))).force_characteristic


# --------------------------------------------------------------------------- dense references
def dense_path_counts(q, n0, segments):
    """Every point against every segment: the count before issue 11."""
    q = np.asarray(q, float).reshape(-1, 2)
    out = np.full(len(q), int(n0))
    if not segments or len(q) == 0:
        return out
    A, B, N = segments
    lo, hi = np.minimum(q.min(axis=0), 0.0), np.maximum(q.max(axis=0), 0.0)
    near = np.all((np.minimum(A, B) <= hi) & (np.maximum(A, B) >= lo), axis=1)
    A, B, N = A[near], B[near], N[near]
    sv = B - A
    cross_a = A[:, 0] * sv[:, 1] - A[:, 1] * sv[:, 0]
    for i, r in enumerate(q):
        sa = r[0] * A[:, 1] - r[1] * A[:, 0] >= 0
        sb = r[0] * B[:, 1] - r[1] * B[:, 0] >= 0
        den = r[0] * sv[:, 1] - r[1] * sv[:, 0]
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = cross_a / den
        hit = (sa != sb) & (den != 0) & (lam > 0) & (lam <= 1)
        out[i] += 2 * int(np.sum(np.sign(r[0] * N[hit, 0] + r[1] * N[hit, 1])))
    return out


def dense_column_counts(n0, segments, D1, D2, columns):
    """One column at a time: (edges, counts, consistent) before issue 11."""
    width = D1 / columns
    xs = (np.arange(columns) + 0.5) * width
    base = dense_path_counts(np.column_stack([xs, np.zeros(columns)]), n0, segments)
    top = dense_path_counts(np.column_stack([xs, np.full(columns, D2)]), n0, segments)
    A, B, N = segments
    x0, x1 = np.minimum(A[:, 0], B[:, 0]), np.maximum(A[:, 0], B[:, 0])
    edges, counts, consistent = [], [], True
    for j, x in enumerate(xs):
        s = np.flatnonzero((x0 <= x) & (x < x1))
        y = A[s, 1] + (x - A[s, 0]) / (B[s, 0] - A[s, 0]) * (B[s, 1] - A[s, 1])
        keep = (y > 0) & (y < D2)
        s, y = s[keep], y[keep]
        o = np.argsort(y, kind="stable")
        y, g = y[o], np.where(N[s[o], 1] > 0, 2, -2)
        c = base[j] + np.concatenate([[0], np.cumsum(g)])
        e = np.concatenate([[0.0], y, [D2]])
        consistent &= not (np.any(c < 0) or c[-1] != top[j])
        ch = np.diff(c) != 0
        edges.append(e[np.concatenate([[True], ch, [True]])])
        counts.append(c[np.concatenate([[True], ch])])
    return edges, counts, consistent


@pytest.fixture(scope="module")
def maps(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "elbow.toml"
    path.write_text(elbow_toml(K=30.0, H1=(0.3,), H1_den=(1.0,), title="islands"))
    island = build_system(load_config(path)).force_characteristic
    out = [two_delay_map(gadi_q(ka), d1_max=1.0, d2_max=0.5, region=False) for ka in (50.0, 125.0, 200.0)]
    out.append(two_delay_map(island, d1_max=0.1, d2_max=0.1, region=False))
    assert any(c.closed for c in out[-1].curves)  # the islands: closed curves, paths crossing twice
    return out


def test_path_counts_equal_every_point_against_every_segment(maps):
    rng = np.random.default_rng(11)
    for m in maps:
        D1, D2 = m.d1_max, m.d2_max
        verts = np.vstack([c.points[:, :2] for c in m.curves])
        q = np.vstack([
            rng.uniform(0, 1, (1500, 2)) * [D1, D2],
            verts[::3],  # on the polylines' vertices: the half-open side rule decides
            [[0, 0], [D1, 0], [0, D2], [D1, D2]],
            np.column_stack([np.linspace(0, D1, 50), np.zeros(50)]),  # on the axes
            np.column_stack([np.zeros(50), np.linspace(0, D2, 50)]),
        ])
        fast = path_counts(q, m.unstable_at_origin, m._segments)
        assert np.array_equal(fast, dense_path_counts(q, m.unstable_at_origin, m._segments))
        assert len(np.unique(fast)) >= 2  # the points are not all on one side of every curve


def test_column_counts_equal_the_counts_one_column_at_a_time(maps):
    for m in maps:
        for cols in (1, 37, 400):
            rc = column_counts(m.unstable_at_origin, m._segments, m.d1_max, m.d2_max, cols)
            e, c, ok = dense_column_counts(m.unstable_at_origin, m._segments, m.d1_max, m.d2_max, cols)
            assert rc.consistent == ok
            assert len(rc.counts) == len(c) == cols and len(rc.d2_edges) == cols
            for a, b in zip(rc.counts, c):
                assert np.array_equal(a, b)
            for a, b in zip(rc.d2_edges, e):
                assert np.array_equal(a, b)
        assert rc.consistent and sum(len(x) for x in rc.counts) > cols  # the curves cut the columns


def test_region_counts_survive_pickling(maps):
    m = maps[-1]
    rc = column_counts(m.unstable_at_origin, m._segments, m.d1_max, m.d2_max, 200)
    back = pickle.loads(pickle.dumps(rc))
    assert back.width_s == rc.width_s and back.consistent == rc.consistent and np.array_equal(back.d1_s, rc.d1_s)
    assert all(np.array_equal(a, b) and a.dtype == b.dtype for a, b in zip(back.counts, rc.counts))
    assert all(np.array_equal(a, b) for a, b in zip(back.d2_edges, rc.d2_edges))
    assert np.array_equal(back.stable_mask(50), rc.stable_mask(50))


def test_box_ends_are_those_of_45_halvings_one_at_a_time():
    P = gadi_q(125.0)
    a0, a1, a2 = T._two_terms(P, ("d1", "d2"))
    a0s, (a1s, a2s), rho = T.scale_polys(a0, [a1, a2])
    polys = (a0s, a1s, a2s)
    (wl, wr), = T._crossing_set(*polys)[0]
    fam = T._Family(polys, wl, wr)
    D1, D2 = 1.0 * rho, 0.5 * rho
    pieces = T._branch_pieces(fam, D1, D2)
    clipped = T._clip_pieces(fam, pieces, D1, D2)
    checked = 0
    for (k1, k2, i0, i1, _full), (_k1, _k2, ta, tb, _f) in zip(pieces, clipped):
        for i, inner, outer, got in ((i0, fam.t[i0], fam.t[max(i0 - 1, 0)], ta),
                                     (i1, fam.t[min(i1, len(fam.t) - 1)], fam.t[min(i1 + 1, len(fam.t) - 1)], tb)):
            if inner == outer or i >= len(fam.t) - 1 and got == fam.t[-1]:
                continue
            a, b = inner, outer
            for _ in range(45):
                m = 0.5 * (a + b)
                x1, x2, _w = fam.point(np.array([m]), k1, k2)
                if max(-x1[0], x1[0] - D1, -x2[0], x2[0] - D2) <= 0:
                    a = m
                else:
                    b = m
            assert abs(got - a) <= 4 * math.ulp(a), (k1, k2, got, a)
            x1, x2, _w = fam.point(np.array([got]), k1, k2)
            assert min(abs(x1[0]), abs(x1[0] - D1), abs(x2[0]), abs(x2[0] - D2)) <= 1e-12 * D1  # on the box
            checked += 1
    assert checked >= 4


@pytest.mark.parametrize("i", range(len(GOLDEN["maps"])))
def test_maps_equal_those_of_the_code_before_issue_11(i):
    g = GOLDEN["maps"][i]
    m = two_delay_map(gadi_q(g["KA"]), ("d1", "d2"), *GOLDEN["box"], GOLDEN["points"], columns=GOLDEN["columns"])
    assert np.allclose(m.crossing_set_rad_s, g["crossing_set_rad_s"], rtol=1e-13, atol=0)
    assert len(m.curves) == len(g["curves"]) >= 3
    for c, gc in zip(m.curves, g["curves"]):
        assert list(c.k) == gc["k"] and c.closed == gc["closed"] and c.unstable_side == gc["unstable_side"]
        pts = np.array(gc["points"])
        assert np.all(np.abs(c.points - pts) <= 1e-6 * np.maximum(np.abs(pts), 1e-3))
        assert np.allclose(c.normals, gc["normals"], rtol=0, atol=1e-6)
    assert m.region.consistent == g["consistent"]
    assert [list(c) for c in m.region.counts] == g["counts"]
    for e, ge in zip(m.region.d2_edges, g["edges"]):
        assert len(e) == len(ge) and np.allclose(e, ge, rtol=0, atol=1e-7)


def test_sweep_equals_one_map_per_value_serial_and_on_the_pool():
    kas = [50.0, 87.5, 200.0]
    want = [two_delay_map(gadi_q(ka), ("d1", "d2"), 1.0, 0.5, 120) for ka in kas]
    for ex in (SerialExecutor(), PoolExecutor(2)):
        with ex:
            sw = DS.sweep_maps(CFG, "controller.KA", kas, 1.0, 0.5, points=120, executor=ex)
        assert list(sw.values) == kas
        for m, w in zip(sw.maps, want):
            assert len(m.curves) == len(w.curves) >= 3
            for c, cw in zip(m.curves, w.curves):
                assert c.k == cw.k and np.array_equal(c.points, cw.points) and np.array_equal(c.normals, cw.normals)
            assert all(np.array_equal(a, b) for a, b in zip(m.region.counts, w.region.counts))
            assert all(np.array_equal(a, b) for a, b in zip(m.region.d2_edges, w.region.d2_edges))
            q = np.array([[0.3, 0.1], [0.9, 0.45], [0.05, 0.4]])
            assert np.array_equal(m.unstable_count(q[:, 0], q[:, 1]), w.unstable_count(q[:, 0], q[:, 1]))


def test_a_sweep_on_the_pool_runs_in_chunks_with_the_same_maps_and_progress_per_value():
    from strongarm.analysis.delays.sweeps import _chunk_size

    assert _chunk_size(151, 1) == 1 and _chunk_size(151, 2) == 10 and _chunk_size(3, 2) == 1
    kas = list(np.linspace(50.0, 200.0, 20))
    serial = DS.sweep_maps(CFG, "controller.KA", kas, 1.0, 0.5, points=60)
    steps = []
    with PoolExecutor(2) as ex:
        pooled = DS.sweep_maps(CFG, "controller.KA", kas, 1.0, 0.5, points=60, executor=ex,
                               progress=lambda d, n: steps.append((d, n)))
    assert steps[-1] == (20, 20) and all(n == 20 for _d, n in steps)
    assert [d for d, _n in steps] == sorted({d for d, _n in steps}) and len(steps) == 10  # 10 chunks of 2
    assert len(pooled.maps) == len(serial.maps) == 20
    for a, b in zip(pooled.maps, serial.maps):
        assert len(a.curves) == len(b.curves)
        assert all(np.array_equal(c.points, d.points) for c, d in zip(a.curves, b.curves))
        assert all(np.array_equal(x, y) for x, y in zip(a.region.counts, b.region.counts))
