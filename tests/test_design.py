"""Robust design (issue 8): the acceptance tests of the search, the adversary and the Pareto front."""

import numpy as np
import pytest
from scipy.optimize import brentq

from strongarm.analysis.delays import single_delay
from strongarm.analysis.exact import parametric, stability, stable_interval
from strongarm.config import build_system
from strongarm.design.adversary import worst_person
from strongarm.design.builder import Builder
from strongarm.design.objectives import Static
from strongarm.design.pareto import pareto_front
from strongarm.design.requirements import DelayMargin, Sampled, Stability
from strongarm.design.search import InfeasibleError, Problem, robust_search
from strongarm.design.uncertainty import UncertaintySet, parse_human
from strongarm.design.variables import parse_tune


def _problem(cfg, tunes, reqs, humans=(), seed=0):
    b = Builder(cfg)
    variables = [parse_tune(t, cfg) for t in tunes]
    uset = UncertaintySet(tuple(parse_human(h, cfg) for h in humans))
    return Problem(b, variables, uset, Static(b), [r(b) for r in reqs], seed=seed)


def test_part2_one_variable_equals_the_end_of_the_exact_stable_interval(part2_constrained):
    iv = stable_interval(part2_constrained, "compensator.Kh")
    assert iv.end_kind[1] == "crossing"
    prob = _problem(part2_constrained, ["compensator.Kh=1:200"], [Stability])
    res = robust_search(prob, {"compensator.Kh": 15.0})
    assert res.converged
    assert res.design["compensator.Kh"] == pytest.approx(iv.range[1], rel=1e-6)
    assert res.design["compensator.Kh"] <= iv.range[1]  # on the stable side
    assert stability(build_system(part2_constrained.with_value("compensator.Kh", res.design["compensator.Kh"]))).stable


def test_part2_abscissa_margin_shrinks_the_interval_to_where_the_abscissa_is_minus_sigma(part2_constrained):
    sigma = 0.5
    make = parametric(part2_constrained, "compensator.Kh")
    iv = stable_interval(part2_constrained, "compensator.Kh")
    # independent: the rightmost root's real part against Kh, root-found
    ref = brentq(lambda k: stability(make(k)).rightmost_root.real + sigma, 15.0, iv.range[1], xtol=1e-12)
    prob = _problem(part2_constrained, ["compensator.Kh=1:200"],
                    [lambda b: Stability(b, sigma_min=sigma)])
    res = robust_search(prob, {"compensator.Kh": 15.0})
    assert res.design["compensator.Kh"] == pytest.approx(ref, rel=1e-6)
    assert res.design["compensator.Kh"] < iv.range[1]


def _bisect(f, a, b, n=60):
    fa = f(a)
    for _ in range(n):
        m = 0.5 * (a + b)
        if (f(m) >= 0) == (fa >= 0):
            a, fa = m, f(m)
        else:
            b = m
    return 0.5 * (a + b)


@pytest.mark.parametrize("D", [0.15, 0.16, 0.17])
def test_gadi_largest_KA_with_critical_delay_at_least_D_agrees_with_bisection(gadi, D):
    def crit(KA):
        return single_delay(build_system(gadi.with_value("controller.KA", float(KA))).force_characteristic).critical_delay_s

    ref = _bisect(lambda k: crit(k) - D, 50.0, 300.0)
    prob = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=D)])
    res = robust_search(prob, {"controller.KA": 125.0})
    assert res.design["controller.KA"] == pytest.approx(ref, rel=1e-6)
    assert crit(res.design["controller.KA"]) >= D


def test_adversary_finds_an_interior_worst_person(gadi):
    """The spectral abscissa of Gadi's device against the velocity-reflex delay d2 peaks inside
    [0, 0.08] s: the worst person of this box is not a vertex."""
    b = Builder(gadi)
    uset = UncertaintySet((parse_human("human.d2=0:0.08", gadi), parse_human("human.K=-10%:+10%", gadi)))
    req = Stability(b)
    design = {"controller.KA": 125.0}
    wc = worst_person(lambda p: req.evaluate(design, p), uset, seed=0)
    vertices = [req.evaluate(design, uset.point({}, u)) for u in uset.vertex_units()]
    assert wc.where == "interior" and not wc.at_vertex
    assert 0.0 < wc.person["human.d2"] < 0.08
    assert wc.value < min(vertices) - 1.0  # far worse than every vertex
    # no point of a grid is worse than what the adversary found (to the grid's resolution)
    grid = [req.evaluate(design, {"human.d2": d2, "human.K": K})
            for d2 in np.linspace(0, 0.08, 17) for K in np.linspace(3.6, 4.4, 3)]
    assert wc.value <= min(grid) + 1e-6


def test_pareto_front_is_monotone_and_every_point_is_reverified(gadi):
    prob = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=0.12)])
    pts, notes = pareto_front(prob, {"controller.KA": 125.0}, 0.12, 3, verify_samples=4)
    assert len(pts) == 3, notes  # D = 0.18, 0.12, 0.06 s
    D = [p.delay_margin_s for p in pts]
    obj = [p.objective for p in pts]
    assert D == sorted(D, reverse=True)
    assert all(b >= a for a, b in zip(obj, obj[1:]))  # less delay margin, at least as much amplification
    for p in pts:
        c = p.certificate
        assert c.holds
        assert c.verified.spectral["unstable"] == 0 and c.verified.spectral["people"] >= 1
        assert c.verified.simulated["unstable"] == 0
        assert next(r for r in c.requirements if r.name.startswith("delay margin")).margin >= 0


def test_search_is_deterministic_for_a_seed(gadi):
    def go(seed):
        prob = _problem(gadi, ["controller.KA=1:300", "controller.Kd=10:200"],
                        [Stability, lambda b: DelayMargin(b, D=0.16)], seed=seed)
        prob.popsize, prob.maxiter = 5, 8
        return robust_search(prob, {"controller.KA": 125.0, "controller.Kd": 65.0})

    a, b = go(3), go(3)
    assert a.design == b.design and a.objective == b.objective and a.evaluations == b.evaluations


def test_robust_design_meets_the_requirement_at_the_worst_person(gadi):
    prob = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=0.13)],
                    humans=["human.K=-20%:+20%"])
    prob.popsize, prob.maxiter = 5, 15
    res = robust_search(prob, {"controller.KA": 125.0})
    dm = prob.requirements[1]
    assert dm.evaluate(res.design, {"human.K": 4.8}) == pytest.approx(0.0, abs=1e-9)  # the stiffest arm binds
    for K in np.linspace(3.2, 4.8, 5):
        assert dm.evaluate(res.design, {"human.K": float(K)}) >= 0
    # the nominal design alone would be too optimistic for the box
    nominal = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=0.13)])
    assert robust_search(nominal, {"controller.KA": 125.0}).design["controller.KA"] > res.design["controller.KA"]


def test_infeasible_names_the_binding_requirement_and_best_margin(gadi):
    prob = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=0.5)])
    with pytest.raises(InfeasibleError, match=r"meets delay margin \(equal delays up to 0.5 s\) for the nominal person: best margin -0\.\d+ s \(at controller.KA = "):
        robust_search(prob, {"controller.KA": 125.0})


def test_sampled_requirement_agrees_with_the_sampled_analysis(gadi):
    from strongarm.analysis.sampled import sampled_stability

    b = Builder(gadi)
    for rate in (1000.0, 50.0):
        r = Sampled(b, rate_hz=rate)
        m = r.evaluate({"controller.KA": 125.0}, {})
        s = sampled_stability(build_system(gadi), 1.0 / rate)
        assert (m > 0) == s.stable
        assert m == pytest.approx(1.0 - s.spectral_radius, abs=1e-11)


def test_part1_alpha_under_small_gain_equals_the_end_of_the_small_gain_interval(part1):
    """Part I designs alpha by the small-gain condition: the smallest alpha (most amplification)
    it allows is the lower end of analyze's small-gain interval."""
    from strongarm.analysis.small_gain import small_gain_interval
    from strongarm.design.requirements import SmallGain

    iv = small_gain_interval(part1, "compensator.alpha")
    assert iv.end_kind[0] == "crossing"
    prob = _problem(part1, ["compensator.alpha=0.05:2"], [Stability, SmallGain])
    res = robust_search(prob, {"compensator.alpha": 0.5})
    assert res.design["compensator.alpha"] == pytest.approx(iv.range[0], rel=1e-6)
    assert res.design["compensator.alpha"] >= iv.range[0]


def test_fixed_amplification_maximise_the_delay_margin_round_trips_gadi(gadi):
    """The other way round: |f_en/f_eh| >= its value at K_A = 125, maximise the equal-delay critical
    delay; it falls with K_A above the jump, so the design is K_A = 125 and d_crit 0.15993 s."""
    from strongarm.analysis.amplification import static_amplification
    from strongarm.design.objectives import DelayMarginObjective
    from strongarm.design.requirements import AmplificationFloor

    A = static_amplification(build_system(gadi))
    b = Builder(gadi)
    prob = Problem(b, [parse_tune("controller.KA=1:300", gadi)], UncertaintySet(), DelayMarginObjective(b),
                   [Stability(b), AmplificationFloor(b, A=A)])
    res = robust_search(prob, {"controller.KA": 200.0})
    assert res.design["controller.KA"] == pytest.approx(125.0, rel=1e-6)
    assert res.objective == pytest.approx(single_delay(build_system(gadi).force_characteristic).critical_delay_s,
                                          rel=1e-6)


def test_a_design_bound_by_the_sampled_loop_is_stable_by_the_sampled_analysis(part2_constrained):
    """Regression: the margin was 1 - max|z| while the analysis calls a loop stable only for
    max|z| < 1 - 1e-12, so the boundary search returned designs the analysis (and export-c) reject."""
    from strongarm.analysis.sampled import sampled_stability

    prob = _problem(part2_constrained, ["compensator.Kh=1:200"], [Stability, lambda b: Sampled(b, rate_hz=1000.0)])
    res = robust_search(prob, {"compensator.Kh": 15.0})
    s = sampled_stability(build_system(part2_constrained.with_value("compensator.Kh", res.design["compensator.Kh"])),
                          1e-3)
    assert s.stable and s.spectral_radius == pytest.approx(1.0, abs=1e-9)  # on the boundary, on its stable side


def test_fixed_order_compensator_by_zeros_poles_gain(tmp_path):
    """A transfer-function H1 given by gain, zeros and poles: its entries are design variables,
    a pole's bounds must stay in the open left half-plane, and the design is stable."""
    from pathlib import Path

    from strongarm.config import load_config
    from strongarm.config import get_path as get_value
    from strongarm.errors import ConfigError

    src = Path(__file__).parent / "data" / "design_leadlag.toml"
    cfg = load_config(src)
    with pytest.raises(ConfigError, match=r"--tune compensator.H1.poles\[0\]: a pole must stay in the open left"):
        parse_tune("compensator.H1.poles[0]=-50:1", cfg)
    with pytest.raises(ConfigError, match=r"--tune compensator.H1.gain\[0\]: is not a list, so it cannot be indexed"):
        parse_tune("compensator.H1.gain[0]=1:2", cfg)
    v = parse_tune("compensator.H1.poles[1]=-2000:-50", cfg)
    assert v.log and v.from_unit(0.0) == -2000.0 and v.from_unit(1.0) == -50.0
    assert v.from_unit(v.to_unit(-300.0)) == pytest.approx(-300.0, rel=1e-12)
    prob = _problem(cfg, ["compensator.H1.gain=100:100000", "compensator.H1.poles[1]=-2000:-50"], [Stability])
    prob.popsize, prob.maxiter = 5, 10
    res = robust_search(prob, {"compensator.H1.gain": 4915.2, "compensator.H1.poles[1]": -100.0})
    assert -2000.0 <= res.design["compensator.H1.poles[1]"] <= -50.0
    b = prob.builder
    c = b.config(res.design, {})
    assert get_value(c.raw, "compensator.H1.poles[1]") == res.design["compensator.H1.poles[1]"]
    assert stability(b.system(res.design, {})).stable
    assert res.objective > Static(b).value({"compensator.H1.gain": 4915.2, "compensator.H1.poles[1]": -100.0}, {})


def test_certificate_labels_box_checks_sampled_and_never_proved(gadi):
    from strongarm.design.certificate import certify

    prob = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=0.12)],
                    humans=["human.d2=0:0.08"])
    cert = certify(prob, {"controller.KA": 125.0}, verify=False)
    assert [r.method for r in cert.requirements] == ["sampled", "sampled"]
    assert [r.evaluation_method for r in cert.requirements] == ["exact", "exact"]
    assert cert.objective["method"] == "sampled"
    assert any("not a proof" in n for n in cert.notes)
    assert cert.seed == 0 and {"numpy", "scipy", "strongarm", "python"} <= set(cert.versions)
    assert cert.tolerances["stability"] == 1e-9
    # nominal only: the requirement's own label
    nom = _problem(gadi, ["controller.KA=1:300"], [Stability])
    assert certify(nom, {"controller.KA": 125.0}, verify=False).requirements[0].method == "exact"


def test_spread_front_is_monotone_and_every_point_is_reverified(gadi):
    from strongarm.design.pareto import spread_front

    prob = _problem(gadi, ["controller.KA=1:300"], [Stability, lambda b: DelayMargin(b, D=0.14)],
                    humans=["human.K=-20%:+20%"])
    prob.popsize, prob.maxiter = 5, 12
    pts, notes = spread_front(prob, {"controller.KA": 125.0}, 2, verify_samples=4)
    assert [p.scale for p in pts] == [1.0, 0.5], notes
    assert pts[1].box[0].lo == pytest.approx(3.6) and pts[1].box[0].hi == pytest.approx(4.4)
    assert pts[0].objective <= pts[1].objective  # a narrower spread of people, at least as much amplification
    for p in pts:
        assert p.certificate.holds
        assert p.certificate.verified.spectral["unstable"] == 0 and p.certificate.verified.simulated["unstable"] == 0
