"""Issue 12 item 11: every stable interval of a parameter, also when its configured value is
unstable, each end with its kind and crossing frequency; checked against brute-force root scans."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from strongarm.analysis.exact import stability, stable_interval
from strongarm.config import build_system, load_config

# Delta = a(s) + Kh b(s) with a, b below (S_h = 1, free space, H1 = Kh): stable for
# 0 <= Kh < ~1.0106 and Kh > ~78.35, unstable in between; configured inside the unstable window.
A = [1.0, 1.633, 10.549, 7.823, 25.598]
B = [1.0, 0.879, 0.26, 0.029]
TWO_WINDOWS = f"""
title = "made-up loop with two stable windows in Kh"
model = "extender"
[extender]
type = "transfer"
G_e  = {{ num = {B}, den = {A} }}
S_eh = 0.0
S_en = 0.0
[human]
type = "impedance"
S_h = 1.0
[environment]
type = "free"
[compensator]
type = "first_order"
Kh = 10.0
Kr = 1.0
Kad = 1.0
tau = 0.0
"""


@pytest.fixture
def two_windows(tmp_path):
    p = tmp_path / "two_windows.toml"
    p.write_text(TWO_WINDOWS)
    return p


def _in_windows(ivs, p):
    for w in ivs.intervals:
        lo_ok = w.lo is None or p > w.lo or (w.closed[0] and p == w.lo)
        hi_ok = w.hi is None or p < w.hi or (w.closed[1] and p == w.hi)
        if lo_ok and hi_ok:
            return True
    return False


def _near_an_end(ivs, p, rtol=1e-6):
    return any(e is not None and abs(p - e) <= rtol * max(1.0, abs(e)) for w in ivs.intervals for e in (w.lo, w.hi))


def _brute_force(ivs, values, stable_fn):
    bad = [p for p in values if not _near_an_end(ivs, p) and _in_windows(ivs, p) != stable_fn(p)]
    assert not bad, f"windows disagree with the brute-force scan at {bad[:5]}"


def test_two_stable_windows_around_an_unstable_value(two_windows):
    from strongarm.analysis.intervals import stable_intervals

    cfg = load_config(two_windows)
    ivs = stable_intervals(cfg, "compensator.Kh")
    assert not ivs.stable_at_value and ivs.exact and ivs.search_range == (None, None)
    assert len(ivs.intervals) == 2
    w1, w2 = ivs.intervals
    assert (w1.lo, w1.lo_kind, w1.closed[0]) == (0.0, "domain", True)
    assert w1.hi_kind == "complex_pair" and w2.lo_kind == "complex_pair"
    assert w2.hi is None and w2.hi_kind == "unbounded"
    assert not w1.contains_value and not w2.contains_value
    # brute force: numpy roots of a + Kh b, written out here, on a dense grid of Kh
    values = np.concatenate([[0.0], np.geomspace(1e-4, 1e5, 4001)])
    _brute_force(ivs, values, lambda k: bool(np.all(np.roots(np.polyadd(A, k * np.asarray(B))).real < 0)))
    # each crossing end: a + Kh b vanishes at j w (the reported frequency)
    for p, w in ((w1.hi, w1.hi_frequency_rad_s), (w2.lo, w2.lo_frequency_rad_s)):
        d = np.polyval(np.polyadd(A, p * np.asarray(B)), 1j * w)
        scale = np.polyval(np.abs(A), w) + p * np.polyval(np.abs(B), w)
        assert abs(d) <= 1e-9 * scale


def test_stepped_scan_agrees_with_the_exact_windows(two_windows):
    """The fallback (scan + Brent) on the same parameter finds the same ends (independent method)."""
    from strongarm.analysis import intervals as I
    from strongarm.analysis.exact import parametric

    cfg = load_config(two_windows)
    exact = I.stable_intervals(cfg, "compensator.Kh")
    make = parametric(cfg, "compensator.Kh")
    wins = I._scan_all(make, 10.0, 0.0, 1e4, "domain", "search_bound", False, 0.02, lambda p: I._stable_at(make, p))
    assert len(wins) == 2
    assert wins[0].lo == 0.0 and wins[0].closed[0]
    # the scan's margin counts Re < -1e-9 |root| as stable (STABILITY_TOL), which moves its zero by
    # about 1e-9 |root| / |dRe/dKh| ~ 2e-8 relative here; the exact ends are the axis crossings
    assert wins[0].hi == pytest.approx(exact.intervals[0].hi, rel=1e-7)
    assert wins[1].lo == pytest.approx(exact.intervals[1].lo, rel=1e-7)
    assert wins[0].hi_frequency_rad_s == pytest.approx(exact.intervals[0].hi_frequency_rad_s, rel=1e-6)
    assert wins[1].hi == 1e4 and wins[1].hi_kind == "search_bound"


def test_part2_kh_unstable_value_gets_the_stable_interval_below(part2):
    """Part II at K_h = 200 is unstable; its stable interval 0 <= K_h < 122 (Fig. 11) is still given."""
    from strongarm.analysis.intervals import stable_intervals

    ref = stable_interval(part2, "compensator.Kh")  # the configured K_h = 15 is stable
    cfg = part2.with_value("compensator.Kh", 200.0)
    assert stable_interval(cfg, "compensator.Kh").range is None
    ivs = stable_intervals(cfg, "compensator.Kh")
    assert not ivs.stable_at_value
    assert len(ivs.intervals) == 1
    w = ivs.intervals[0]
    assert w.lo == 0.0 and w.closed[0] and not w.contains_value
    assert w.hi == pytest.approx(ref.range[1], rel=1e-10)
    assert w.hi_kind == "complex_pair"
    assert w.hi_frequency_rad_s == pytest.approx(ref.crossing_frequency_rad_s[1], rel=1e-8)
    values = np.concatenate([[0.0], np.geomspace(1e-2, 1e5, 1201)])
    _brute_force(ivs, values, lambda k: stability(build_system(part2.with_value("compensator.Kh", float(k)))).stable)
    # at the configured (stable) K_h = 15 the window holding it is the single exact interval
    same = stable_intervals(part2, "compensator.Kh")
    (h,) = [x for x in same.intervals if x.contains_value]
    assert (h.lo, h.hi) == pytest.approx(ref.range, rel=1e-12)


def test_gadi_ka_with_delays_against_a_spectral_scan(gadi):
    """Gadi et al. with 0.1 s reflex delays: the K_A windows (crossings with delays, classified by
    the spectral method) against a scan of the spectral verdict over K_A."""
    from strongarm.analysis.intervals import stable_intervals

    cfg = gadi.with_value("human.d1", 0.1).with_value("human.d2", 0.1)
    ivs = stable_intervals(cfg, "controller.KA")
    assert not ivs.exact and ivs.search_range == (1.25, 12500.0)
    assert ivs.stable_at_value and sum(w.contains_value for w in ivs.intervals) == 1
    lo_end = ivs.intervals[0]
    assert lo_end.lo_kind == "complex_pair" and lo_end.lo_frequency_rad_s > 0
    assert any("frequency grid" in n for n in ivs.notes)
    values = np.geomspace(1.3, 12000.0, 41)
    _brute_force(ivs, values, lambda k: stability(build_system(cfg.with_value("controller.KA", float(k)))).stable)
    # the crossing end against Brent on the spectral verdict's rightmost real part
    p = lo_end.lo
    below = stability(build_system(cfg.with_value("controller.KA", p * (1 - 1e-4))))
    above = stability(build_system(cfg.with_value("controller.KA", p * (1 + 1e-4))))
    assert above.stable and not below.stable
    assert abs(below.rightmost_root.imag) == pytest.approx(lo_end.lo_frequency_rad_s, rel=1e-3)


def test_gadi_ka_without_delays_is_stable_on_the_whole_domain(gadi):
    from strongarm.analysis.intervals import stable_intervals

    ivs = stable_intervals(gadi, "controller.KA")
    assert ivs.exact and len(ivs.intervals) == 1
    w = ivs.intervals[0]
    assert (w.lo, w.hi, w.lo_kind, w.hi_kind, w.closed[0]) == (0.0, None, "domain", "unbounded", True)
    values = np.concatenate([[0.0], np.geomspace(1e-3, 1e6, 200)])
    _brute_force(ivs, values, lambda k: stability(build_system(gadi.with_value("controller.KA", float(k)))).stable)


def test_cli_text_and_json_list_every_window(two_windows):
    def run(*args):
        p = subprocess.run([sys.executable, "-m", "strongarm.cli", *args], capture_output=True, text=True)
        return p.returncode, p.stdout, p.stderr

    code, out, err = run("analyze", str(two_windows), "--gain", "compensator.Kh")
    assert code == 0, err
    assert "stable windows   2" in out
    assert "complex pair at +-1.7489 rad/s" in out and "complex pair at +-0.59372 rad/s" in out
    code, out, err = run("analyze", str(two_windows), "--gain", "compensator.Kh", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["exact"]["range"] is None  # the old single-interval field: unstable at the configured value
    wins = d["exact"]["intervals"]["windows"]
    assert [w["end_kind"] for w in wins] == [["domain", "complex_pair"], ["complex_pair", "unbounded"]]
    assert wins[0]["range"][0] == 0.0 and wins[1]["range"][1] is None
    assert math.isclose(wins[0]["crossing_frequency_rad_s"][1], 1.74889791977513, rel_tol=1e-6)


def test_extreme_configured_value_still_gives_the_true_windows(part2):
    """At K_h = 1e200 the affine parts taken around the configured value lose a(s) to rounding; the
    list is then rebuilt around K_h = 1 and must not claim the unstable value is in a window."""
    from strongarm.analysis import analyze
    from strongarm.analysis.intervals import stable_intervals

    cfg = part2.with_value("compensator.Kh", 1e200)
    with np.errstate(over="ignore", invalid="ignore"):  # as the CLI runs: the roots at 1e200 overflow
        ivs = stable_intervals(cfg, "compensator.Kh")
        a = analyze(cfg, gain="compensator.Kh", include_variants=False)  # the verdict cross-check passes
    assert not ivs.stable_at_value
    assert [(w.lo, w.contains_value) for w in ivs.intervals] == [(0.0, False)]
    assert ivs.intervals[0].hi == pytest.approx(stable_interval(part2, "compensator.Kh").range[1], rel=1e-10)
    assert [(w.lo, w.contains_value) for w in a.stable_intervals.intervals] == [(0.0, False)]
