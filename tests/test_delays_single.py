"""One delay: textbook cases with closed-form answers, switches, degenerate input."""

import math

import numpy as np
import pytest

from strongarm.analysis.delays import rightmost_roots, single_delay
from strongarm.delay import QPoly
from strongarm.errors import AnalysisError, ModelError, NotSupportedError

s = QPoly([1.0, 0.0])
E = QPoly.delay("tau")


def same_intervals(a, b, rel):
    """Interval lists equal to a relative tolerance (None for an open end)."""
    a, b = list(a), list(b)
    assert len(a) == len(b), (a, b)
    for (l1, h1), (l2, h2) in zip(a, b):
        assert l1 == pytest.approx(l2, rel=rel, abs=1e-300)
        assert (h1 is None) == (h2 is None)
        if h1 is not None:
            assert h1 == pytest.approx(h2, rel=rel)
    return True


def rhp_count(P, d, name="tau"):
    rr = rightmost_roots(P, {name: d}, count=1, verify=False)
    return sum(1 for z in rr.all_roots if z.real > rr.margin)


# --------------------------------------------------------------------------- closed forms
@pytest.mark.parametrize("a", [0.5, 2.0, 1e3, 1e-3])
def test_pure_delayed_feedback_critical_delay_is_pi_over_2a(a):
    # x'(t) = -a x(t - tau):  P = s + a e^{-s tau}
    r = single_delay(s + a * E)
    assert r.stable_at_zero and r.unstable_at_zero == 0
    assert r.critical_delay_s == pytest.approx(math.pi / (2 * a), rel=1e-13)
    assert r.crossing_frequency_rad_s == pytest.approx(a, rel=1e-13)
    assert r.crossing_frequencies_rad_s == pytest.approx((a,), rel=1e-13)
    assert same_intervals(r.stable_intervals, ((0.0, math.pi / (2 * a)),), 1e-13)
    assert r.complete
    for k, sw in enumerate(r.switches):  # every later crossing destabilises further
        assert sw.delay_s == pytest.approx((math.pi / 2 + 2 * math.pi * k) / a, rel=1e-12)
        assert sw.direction == "destabilizing" and sw.count == 2


@pytest.mark.parametrize("a,b", [(1.0, 2.0), (-0.5, 2.0), (0.0, 3.0), (1.5, 1.6)])
def test_instantaneous_plus_delayed_feedback(a, b):
    # x' = -a x(t) - b x(t - tau), |b| > a, a + b > 0:
    # tau* = arccos(-a/b) / sqrt(b^2 - a^2), w = sqrt(b^2 - a^2)
    r = single_delay(s + a + b * E)
    w = math.sqrt(b * b - a * a)
    assert r.critical_delay_s == pytest.approx(math.acos(-a / b) / w, rel=1e-12)
    assert r.crossing_frequency_rad_s == pytest.approx(w, rel=1e-12)
    assert r.switches[0].direction == "destabilizing"


def test_stable_for_all_delays_when_b_below_a():
    r = single_delay(s + 2.0 + 1.0 * E)
    assert r.stable_at_zero and r.stable_for_all_delays
    assert r.critical_delay_s is None and r.crossing_frequency_rad_s is None
    assert r.switches == () and r.crossing_frequencies_rad_s == ()
    assert r.stable_intervals == ((0.0, None),) and r.complete
    assert any("no real crossing frequency" in n for n in r.notes)
    for d in (0.1, 10.0, 200.0):
        assert rightmost_roots(s + 2.0 + 1.0 * E, {"tau": d}).stable
    # a delay too long for the size budget is refused, not guessed
    with pytest.raises(AnalysisError, match=r"implausibly long for a reflex.*max_size=\d+"):
        rightmost_roots(s + 2.0 + 1.0 * E, {"tau": 1e4})


def test_unstable_at_zero_delay_and_never_stable():
    # x' = -x + 2 x(t - tau): P(0) = -1 < 0, a real root stays in the RHP
    P = s + 1.0 - 2.0 * E
    r = single_delay(P, verify=True)
    assert not r.stable_at_zero and r.unstable_at_zero == 1
    assert r.critical_delay_s is None and r.stable_intervals == ()
    assert r.complete and r.verified
    # its crossing (w = sqrt 3, tau = (2 pi - pi/3)/sqrt 3) only adds unstable roots
    assert r.switches[0].delay_s == pytest.approx((2 * math.pi - math.pi / 3) / math.sqrt(3), rel=1e-12)
    assert r.switches[0].direction == "destabilizing"


def test_unstable_at_zero_delay_becomes_stable():
    # x'' - 0.1 x' + 2 x - x(t - tau) = 0: negative damping, the delayed
    # position feedback adds damping  ~ tau s for small tau.
    P = s * s - 0.1 * s + 2.0 - 1.0 * E
    r = single_delay(P, verify=True)
    assert not r.stable_at_zero and r.unstable_at_zero == 2
    # closed form: |A|^2 = |B|^2 -> w^4 - 3.99 w^2 + 3 = 0 ; e^{-j w tau} = -A/B = A(jw)
    w2 = np.roots([1.0, -3.99, 3.0])
    wm, wp = np.sqrt(np.sort(w2))
    tau = lambda w: ((-np.angle(2 - w * w - 0.1j * w)) % (2 * np.pi)) / w  # noqa: E731
    assert r.crossing_frequencies_rad_s == pytest.approx((wm, wp), rel=1e-12)
    assert same_intervals(r.stable_intervals, ((tau(wm), tau(wp)),), 1e-12)
    assert r.switches[0].direction == "stabilizing" and r.switches[1].direction == "destabilizing"
    assert r.critical_delay_s is None and r.verified
    lo, hi = r.stable_intervals[0]
    assert rhp_count(P, 0.5 * lo) == 2 and rhp_count(P, 0.5 * (lo + hi)) == 0 and rhp_count(P, 1.01 * hi) == 2


@pytest.mark.parametrize("a,b,c,n_intervals", [(0.1, 1.0, 0.5, 2), (0.05, 1.0, 0.3, 3), (0.1, 1.0, 0.2, 5)])
def test_cooke_grossman_oscillator_has_stability_switches(a, b, c, n_intervals):
    # x'' + a x' + b x + c x(t - tau) = 0 (Cooke & Grossman 1982): two crossing
    # frequencies w+ > w-, w+ destabilising, w- stabilising; stability is lost
    # and regained until the denser w+ sequence wins.
    P = s * s + a * s + b + c * E
    r = single_delay(P, verify=True)
    disc = math.sqrt((2 * b - a * a) ** 2 - 4 * (b * b - c * c))
    wp = math.sqrt((2 * b - a * a + disc) / 2)
    wm = math.sqrt((2 * b - a * a - disc) / 2)
    th = lambda w: (-np.angle(-(b - w * w + 1j * a * w) / c)) % (2 * np.pi)  # noqa: E731
    assert r.crossing_frequencies_rad_s == pytest.approx((wm, wp), rel=1e-12)
    dp = [(th(wp) + 2 * math.pi * k) / wp for k in range(40)]
    dm = [(th(wm) + 2 * math.pi * k) / wm for k in range(40)]
    # expected intervals from the closed-form sequences
    ev = sorted([(d, +2) for d in dp] + [(d, -2) for d in dm])
    n, lo, expect = 0, 0.0, []
    for d, ch in ev:
        if n == 0:
            expect.append((lo, d))
        n += ch
        lo = d
        if n > 2 * len(dm):
            break
    expect = [iv for iv in expect if iv[1] > iv[0]][:n_intervals]
    assert len(r.stable_intervals) == n_intervals
    assert same_intervals(r.stable_intervals, expect, 1e-11)
    assert r.complete and r.verified
    assert r.critical_delay_s == pytest.approx(th(wp) / wp, rel=1e-12)
    for sw in r.switches:
        assert sw.direction == ("destabilizing" if abs(sw.frequency_rad_s - wp) < 1e-9 else "stabilizing")


def test_every_crossing_is_a_root_on_the_axis():
    P = s * s + 0.1 * s + 1.0 + 0.2 * E
    r = single_delay(P, horizon_s=40.0)
    assert r.horizon_s == 40.0
    for sw in r.switches:
        v = P.evaluate(1j * sw.frequency_rad_s, {"tau": sw.delay_s})
        assert abs(v) < 1e-12
    assert [sw.delay_s for sw in r.switches] == sorted(sw.delay_s for sw in r.switches)


# --------------------------------------------------------------------------- commensurate delays
def test_commensurate_multiple_matches_rescaled_single_delay():
    # P(s) = s^2 + 0.2 s + 1 + 0.8 e^{-2 s d}: the same as delay 2 d
    P2 = s * s + 0.2 * s + 1.0 + 0.8 * E * E
    P1 = s * s + 0.2 * s + 1.0 + 0.8 * E
    r2 = single_delay(P2, horizon_s=10.0)
    r1 = single_delay(P1, horizon_s=20.0)
    assert [sw.delay_s for sw in r2.switches] == pytest.approx([sw.delay_s / 2 for sw in r1.switches], rel=1e-12)
    assert same_intervals(r2.stable_intervals, [(lo / 2, hi / 2) for lo, hi in r1.stable_intervals], 1e-12)


def test_genuinely_commensurate_three_terms():
    # e^{-sd} and e^{-2sd} together: Walton-Marshall elimination (degree 4 n in w)
    P = s ** 3 + 2.0 * s * s + 3.0 * s + 1.0 + (0.9 * s * s + 1.2) * E + 0.8 * s * E * E
    r = single_delay(P, horizon_s=15.0, verify=True)
    assert r.switches, "this system has crossings"
    assert r.verified
    for sw in r.switches:
        assert abs(P.evaluate(1j * sw.frequency_rad_s, {"tau": sw.delay_s})) < 1e-11
    # every crossing found by the elimination is confirmed by a sign change of
    # the argument condition on a dense frequency grid (independent search)
    w = np.linspace(1e-3, 20.0, 400_001)
    sj = 1j * w
    a0 = np.polyval([1, 2, 3, 1], sj)
    a1 = np.polyval([0.9, 0, 1.2], sj)
    a2 = np.polyval([0.8, 0], sj)
    # unimodular z solving a2 z^2 + a1 z + a0 = 0 exists where min | |z| - 1 | = 0
    disc = np.sqrt(a1 * a1 - 4 * a2 * a0)
    z = np.stack([(-a1 + disc) / (2 * a2), (-a1 - disc) / (2 * a2)])
    g = np.abs(z) - 1.0
    flips = np.flatnonzero(np.diff(np.sign(g[0])) != 0).tolist() + np.flatnonzero(np.diff(np.sign(g[1])) != 0).tolist()
    grid_w = sorted({round(w[i], 3) for i in flips})
    assert grid_w == pytest.approx(sorted({round(f, 3) for f in r.crossing_frequencies_rad_s}), abs=2e-3)


def test_delay_map_multiples():
    d1, d2 = QPoly.delay("d1"), QPoly.delay("d2")
    P = s * s + 0.5 * s + 2.0 + 1.5 * d1 + 0.7 * s * d2
    r = single_delay(P, {"d1": 2, "d2": 1}, horizon_s=10.0)
    assert r.delay_map == {"d1": 2, "d2": 1}
    for sw in r.switches:
        v = P.evaluate(1j * sw.frequency_rad_s, {"d1": 2 * sw.delay_s, "d2": sw.delay_s})
        assert abs(v) < 1e-12
    # a zero multiple sets that delay to zero
    r0 = single_delay(P, {"d1": 0, "d2": 1})
    r_ref = single_delay(s * s + 0.5 * s + 3.5 + 0.7 * s * d2)
    assert r0.critical_delay_s == pytest.approx(r_ref.critical_delay_s, rel=1e-13)


# --------------------------------------------------------------------------- scaling
@pytest.mark.parametrize("c", [1e3, 1e-3])
def test_scaling_time_and_gain_gives_the_same_delays(c):
    # P_c(s) = 1e6 P(c s) with the delays untouched: crossings at c * d, w / c
    P = s * s + 0.1 * s + 1.0 + 0.2 * E
    terms = {}
    for e, coef in P.terms.items():
        n = len(coef) - 1
        terms[e] = 1e6 * coef * c ** np.arange(n, -1, -1)
    Pc = QPoly(terms, names=P.names)
    r, rc = single_delay(P, horizon_s=30.0), single_delay(Pc, horizon_s=30.0 * c)
    assert len(r.switches) == len(rc.switches)
    for a, b in zip(r.switches, rc.switches):
        assert b.delay_s == pytest.approx(c * a.delay_s, rel=1e-9)
        assert b.frequency_rad_s == pytest.approx(a.frequency_rad_s / c, rel=1e-9)
        assert a.direction == b.direction
    assert same_intervals(rc.stable_intervals, [(c * lo, c * hi) for lo, hi in r.stable_intervals], 1e-9)


# --------------------------------------------------------------------------- degenerate input
def test_delay_free_polynomial_is_refused():
    with pytest.raises(AnalysisError, match="no delay terms"):
        single_delay(s * s + s + 1.0)
    with pytest.raises(AnalysisError, match="no term is delayed"):
        single_delay(s + 1.0 + E, {"tau": 0})


def test_neutral_and_advanced_are_refused():
    with pytest.raises(NotSupportedError, match="neutral"):
        single_delay(s + 1.0 + 0.5 * s * E)
    with pytest.raises(NotSupportedError, match="advanced"):
        single_delay(s + 1.0 + s * s * E)
    with pytest.raises(AnalysisError, match="delay-free part"):
        single_delay(s * E + 1.0 * E * E)


def test_root_at_zero_for_every_delay():
    # x'' + x'(t - tau) = 0 : P = s (s + e^{-s tau})
    r = single_delay(s * s + s * E, verify=True)
    assert r.persistent_roots_rad_s == (0j,)
    assert not r.stable_at_zero and r.stable_intervals == () and r.critical_delay_s is None
    assert not r.stable_for_all_delays
    # the other factor still crosses at tau = pi/2, w = 1
    assert r.switches[0].delay_s == pytest.approx(math.pi / 2, rel=1e-12)
    assert any("never asymptotically stable" in n for n in r.notes)


def test_zero_root_pinned_but_not_a_common_factor():
    # P = s + 1 - e^{-s tau}: P(0) = 0 for every tau, no common factor
    r = single_delay(s + 1.0 - 1.0 * E)
    assert r.stable_intervals == () and r.critical_delay_s is None and not r.stable_at_zero
    assert r.unstable_at_zero is None and r.unstable_counts is None
    assert any("P(0) = 0" in n for n in r.notes)


def test_B_vanishing_at_a_crossing_is_a_persistent_imaginary_root():
    # A(jw) = B(jw) = 0 at w = 1: roots +-j for every tau, reported, never stable
    P = (s * s + 1.0) * (s + 2.0) + (s * s + 1.0) * E
    r = single_delay(P)
    assert sorted(r.persistent_roots_rad_s, key=lambda z: z.imag) == pytest.approx([-1j, 1j])
    assert r.stable_intervals == () and r.critical_delay_s is None and not r.stable_at_zero
    # the remaining factor s + 2 + e^{-s tau} is delay-independent stable: no switches
    assert r.switches == ()


def test_tangential_crossing_touches_without_changing_the_count():
    # |A|^2 - |B|^2 = (1 - w^2)^2: the pair +-j touches the axis at d = 2 pi k and returns
    P = s * s + 1.0 + 0.5 * s - 0.5 * s * E
    r = single_delay(P, horizon_s=15.0, verify=True)
    assert r.crossing_frequencies_rad_s == pytest.approx((1.0,))
    assert [sw.direction for sw in r.switches] == ["touching"] * 3
    assert [sw.delay_s for sw in r.switches] == pytest.approx([0.0, 2 * math.pi, 4 * math.pi])
    assert not r.stable_at_zero and r.verified and not r.complete
    assert same_intervals(r.stable_intervals, [(0.0, 2 * math.pi), (2 * math.pi, 4 * math.pi), (4 * math.pi, 15.0)], 1e-12)
    assert rightmost_roots(P, {"tau": 3.0}).stable


def test_bad_delay_map_messages():
    d1, d2 = QPoly.delay("d1"), QPoly.delay("d2")
    P = s + 2.0 + d1 + d2
    with pytest.raises(ModelError, match="delay_map: unknown delay 'd3'"):
        single_delay(P, {"d1": 1, "d2": 1, "d3": 1})
    with pytest.raises(ModelError, match="no multiple given for delay 'd2'"):
        single_delay(P, {"d1": 1})
    with pytest.raises(ModelError, match="non-negative integer"):
        single_delay(P, {"d1": 1.5, "d2": 1})
    with pytest.raises(ModelError, match="non-negative integer"):
        single_delay(P, {"d1": -1, "d2": 1})
    with pytest.raises(ModelError, match="expected a QPoly"):
        single_delay([1.0, 2.0])
    with pytest.raises(AnalysisError, match="horizon_s"):
        single_delay(s + E, horizon_s=-1.0)
