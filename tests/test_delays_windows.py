"""``delays`` says what holds for equal delays, lists every window, and maps unequal ones.

Regression (issue 12 item 6): the report gave the first crossing with ``d1 = d2`` as "the"
critical delay; the configured 30 ms was stable only in a later window of equal delays, and the
worst case over unequal delays was lower than the equal-delay one, neither said.  The config is
the servo-reflex elbow of ``test_delays_region`` (K = 30, static H1): critical delay 12 ms, stable
again from 16 ms, 17 stable windows of the equal delay.
"""

import json

import numpy as np
import pytest

from strongarm.analysis.delays import rightmost_roots
from strongarm.cli import main
from strongarm.config import build_system, load_config
from test_delays_region import ELBOW


@pytest.fixture(scope="module")
def cfg_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("cfg") / "elbow.toml"
    path.write_text(ELBOW)
    return path


@pytest.fixture(scope="module")
def P(cfg_path):
    return build_system(load_config(cfg_path)).force_characteristic


@pytest.fixture(scope="module")
def report(cfg_path):
    import contextlib
    import io

    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["delays", str(cfg_path), "--json"]) == 0
    js = json.loads(out.getvalue())
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["delays", str(cfg_path)]) == 0
    return js, out.getvalue()


def stable_at(P, d1, d2):
    return bool(rightmost_roots(P, {"d1": float(d1), "d2": float(d2)}, count=1, verify=False).stable)


def test_json_says_the_critical_delay_is_for_equal_delays_and_lists_every_window(report, P):
    d, _text = report
    assert d["critical_delay_is_for"] == "equal delays (d1 = d2 = d)"
    assert d["stability_returns"] is True
    ivs = d["stable_intervals_s"]
    assert len(ivs) >= 10 and d["complete"]
    assert all(hi is not None and hi <= d["horizon_s"] for _lo, hi in ivs[:-1])
    # every window and every gap between them, checked spectrally at its midpoint (the first few)
    for lo, hi in ivs[:4]:
        mid = 0.5 * (lo + hi)
        assert stable_at(P, mid, mid), f"equal delay {mid} should be stable"
    for lo, hi, n in d["unstable_intervals_s"][:3]:
        mid = 0.5 * (lo + hi)
        assert n == 2 and not stable_at(P, mid, mid), f"equal delay {mid} should be unstable"
    # the configured 30 ms lies in the second window, past the critical delay
    lo, hi = d["configured_in_stable_interval_s"]
    assert d["critical_delay_s"] < lo < 0.03 < hi
    assert "--map" in d["independent_delays"]
    assert any("for equal delays" in n and "--map" in n for n in d["notes"])


def test_unequal_delays_lose_stability_earlier_and_the_square_is_checked(report, P):
    d, _text = report
    u = d["unequal_delays"]
    dsq, dc = u["stable_square_s"], d["critical_delay_s"]
    assert 0 < dsq < dc and u["equal_over_unequal"] == pytest.approx(dc / dsq)
    pt = u["nearest_crossing_s"]
    assert max(pt.values()) == pytest.approx(dsq, rel=1e-9)
    # the nearest crossing has a root on the imaginary axis at the reported frequency
    rr = rightmost_roots(P, pt)
    assert abs(rr.rightmost.real) < 1e-6 * u["frequency_rad_s"]
    assert abs(rr.rightmost.imag) == pytest.approx(u["frequency_rad_s"], rel=1e-8)
    # inside the square: stable (random points); just past the crossing along its ray: unstable
    rng = np.random.default_rng(6)
    for a, b in rng.uniform(0.0, 0.98 * dsq, size=(8, 2)):
        assert stable_at(P, a, b)
    assert not stable_at(P, 1.02 * pt["d1"], 1.02 * pt["d2"])


def test_text_says_equal_lists_windows_and_points_to_the_map(report):
    d, text = report
    assert "equal delays (d1 = d2 = d)" in text
    assert "stability returns       yes" in text
    assert "configured delays       lie in the stable window" in text
    assert "stable for every       d1, d2 <=" in text
    assert "--map" in text
    line = next(ln for ln in text.splitlines() if "stable intervals of d" in ln)
    assert line.count("[") == len(d["stable_intervals_s"])  # every window, none dropped


def test_map_summary_gives_the_same_stable_square_and_the_shaded_share(report, cfg_path, tmp_path):
    import contextlib
    import io

    d, _text = report
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        assert main(["delays", str(cfg_path), "--map", "--json", "-o", str(tmp_path / "c.csv"),
                     "--d1-max", "0.1", "--d2-max", "0.1"]) == 0
    m = json.loads(out.getvalue())
    # another box, another tracing: the same nearest crossing
    assert m["stable_square_s"] == pytest.approx(d["unequal_delays"]["stable_square_s"], rel=1e-9)
    assert 0.5 < m["stable_fraction_of_box"] < 1.0
