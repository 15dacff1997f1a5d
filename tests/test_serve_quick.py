"""The designer's fast path: :mod:`strongarm.analysis.quick` is ``analyze`` without the parameter
intervals, and the curves thinned for drawing keep every extremum."""

import re
from pathlib import Path

import numpy as np
import pytest

from strongarm.analysis import analyze
from strongarm.analysis.quick import STAGES, quick_analyze, stages
from strongarm.config import load_config
from strongarm.report.jsonout import analysis_to_json
from strongarm.serve.panels import PART_KEYS, _thin

EXAMPLES = Path(__file__).resolve().parents[1] / "src/strongarm/examples"


def nogain(name, folder):
    text = (EXAMPLES / f"{name}.toml").read_text()
    out = folder / f"{name}.toml"
    out.write_text(re.sub(r"(?m)^gain\s*=.*$", "", text))
    return str(out)


@pytest.mark.parametrize("name,sets,rate", [
    ("gadi2013", [("controller.KA", 120.0)], None),
    ("gadi2013", [("human.d1", 0.05), ("human.d2", 0.2)], None),   # unstable at the configured delays
    ("kazerooni_part2", [("compensator.Kh", 130.0)], None),         # unstable
    ("kazerooni_part2", [], 500.0),
    ("kazerooni1990", [], None),
])
def test_quick_equals_analyze_of_the_config_without_its_gain(tmp_path, name, sets, rate):
    cfg = load_config(nogain(name, tmp_path), sets)
    assert cfg.model.analysis.gain is None
    full = analysis_to_json(analyze(cfg, include_variants=False, rate_hz=rate))
    assert analysis_to_json(quick_analyze(cfg, rate)) == full


def test_without_the_unequal_square_the_delay_study_is_the_same_but_for_it():
    from strongarm.analysis.delay_study import UNEQUAL_SKIPPED, delay_study
    from strongarm.config import build_system

    for sets in ([("controller.KA", 60.0)], [("controller.KA", 300.0), ("human.d1", 0.01)]):
        system = build_system(load_config("gadi2013", sets))
        full, quick = delay_study(system).to_json(), delay_study(system, unequal=False).to_json()
        assert full["unequal_delays"]["stable_square_s"] > 0
        assert quick["unequal_delays"] is None and quick["unequal_delays_note"] == UNEQUAL_SKIPPED
        strip = lambda d: {k: v for k, v in d.items() if k not in ("unequal_delays", "unequal_delays_note")}  # noqa: E731
        assert strip(quick) == strip(full)
    cfg = load_config("gadi2013", [("controller.KA", 60.0)])
    a = analysis_to_json(quick_analyze(cfg))
    b = None
    for _, x in stages(cfg, unequal=False):
        b = analysis_to_json(x)
    assert b["delay"]["unequal_delays"] is None and a["delay"]["unequal_delays"] is not None
    assert {k: v for k, v in b.items() if k != "delay"} == {k: v for k, v in a.items() if k != "delay"}


def test_stages_come_in_order_and_fill_what_they_name():
    cfg = load_config("gadi2013", [("controller.KA", 110.0)])
    seen = []
    for stage, a in stages(cfg):
        seen.append(stage)
        js = analysis_to_json(a)
        if stage == "stability":
            assert a.small_gain is None and a.delay is None and js["poles"]
        if stage == "small_gain":
            assert js["small_gain"]["holds"] is not None and a.delay is None
    assert seen == [s for s in STAGES if s != "sampled"]
    assert a.gain is None and a.exact_range is None and a.notes
    # every key of the analyze --json object is brought by a part or by the final object
    keys = set(analysis_to_json(a))
    assert {k for ks in PART_KEYS.values() for k in ks} <= keys


def test_thinning_keeps_ends_extrema_and_its_budget():
    rng = np.random.default_rng(1)
    n = 10001
    t = np.linspace(0, 10, n)
    ys = [np.sin(7 * t) + 0.01 * rng.standard_normal(n), np.exp(-t) * np.cos(40 * t), rng.standard_normal(n)]
    ys[2][1234] = 50.0  # a spike between evenly spaced samples
    ys[1][4321] = np.nan
    for m in (300, 500):
        idx = _thin(n, m, ys)
        assert idx.size <= m and idx[0] == 0 and idx[-1] == n - 1 and np.all(np.diff(idx) > 0)
        for y in ys:
            assert np.nanmax(y[idx]) == np.nanmax(y) and np.nanmin(y[idx]) == np.nanmin(y)
    assert list(_thin(10, 500, ys)) == list(range(10))


def test_bucket_extrema_are_those_of_each_bucket_one_by_one():
    from strongarm.serve.panels import _bucket_extrema

    rng = np.random.default_rng(7)
    for n, b, k in ((10001, 166, 8), (10001, 79, 3), (97, 5, 1), (50, 7, 0), (12, 12, 2)):
        ys = rng.standard_normal((k, n)).cumsum(axis=1)
        if k:
            ys[0, rng.integers(0, n, 4)] = np.nan
        hi = np.where(np.isfinite(ys), ys, -np.inf)
        lo = np.where(np.isfinite(ys), ys, np.inf)
        size = -(-n // b)
        want = {n - 1}
        for s0 in range(0, n, size):  # each bucket on its own, plain Python
            want.add(s0)
            for y_hi, y_lo in zip(hi, lo):
                seg_hi, seg_lo = list(y_hi[s0:s0 + size]), list(y_lo[s0:s0 + size])
                want.add(s0 + seg_hi.index(max(seg_hi)))
                want.add(s0 + seg_lo.index(min(seg_lo)))
        assert list(_bucket_extrema(n, b, list(zip(hi, lo)))) == sorted(want)
