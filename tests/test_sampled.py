"""The sampled-loop analysis (what the controller rate does to stability)."""

import pytest

from strongarm.analysis import exact
from strongarm.analysis.sampled import sampled_stability
from strongarm.config import build_system, load_example
from strongarm.sim.run import simulate_config


def test_continuous_gain_margin_equals_the_exact_gain_boundary(part2):
    """Scaling the command by k is scaling H1 by k: margin = K_h boundary / K_h."""
    r = sampled_stability(build_system(part2), 1e-3)
    kh = exact.stable_interval(part2, "compensator.Kh").range[1]
    # the bisection declares instability at Re > -1e-9 max(1, |root|): a shift of about 1e-8 in k
    assert r.continuous_gain_margin == pytest.approx(kh / 15.0, rel=1e-7)


def test_fast_sampling_approaches_the_continuous_loop(part2):
    sys = build_system(part2)
    cont = exact.stability(sys).rightmost_root
    errs = [abs(sampled_stability(sys, Ts).rightmost_root - cont) for Ts in (4e-3, 1e-3, 2.5e-4)]
    assert errs[0] > errs[1] > errs[2]
    assert errs[2] < 0.05 * abs(cont.real)


@pytest.mark.parametrize("Kh,Ts", [(115.0, 0.01), (60.0, 0.01), (100.0, 0.002)])
def test_sampled_verdict_and_growth_match_simulation(part2, Kh, Ts):
    cfg = part2.with_value("compensator.Kh", Kh)
    r = sampled_stability(build_system(cfg), Ts)
    s = simulate_config(cfg, duration=30.0, Ts=Ts).summary
    assert s["bounded"] == r.stable
    assert s["growth_rate_per_s"] == pytest.approx(r.rightmost_root.real, rel=0.05, abs=0.02)
    # the held command puts kinks in the signals at every sample; at Ts = 10 ms (about 25 samples
    # per period) they bias the zero-crossing frequency estimate by a few per cent
    assert s["oscillation_frequency_rad_s"] == pytest.approx(abs(r.rightmost_root.imag), rel=0.02 if Ts < 0.005 else 0.1)


def test_computation_delay_costs_margin(part1):
    sys = build_system(part1)
    a = sampled_stability(sys, 1e-3)
    b = sampled_stability(sys, 1e-3, computation_delay=True)
    assert b.gain_margin < a.gain_margin
