"""Issue 12 item 1: the small-gain frequency grid comes from the system's own dynamics, and an
analysis never reports verdicts that contradict each other."""

import math
import subprocess
import sys
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest

from strongarm.analysis import analyze
from strongarm.analysis import small_gain as SG
from strongarm.config import build_system, load_config
from strongarm.delay import QPoly

from elbow import elbow_toml

# The issue's config: a transfer extender (DC motor velocity loop), the servo-reflex arm with
# 30 ms reflex delays, a lifted mass, and an H1 with a lightly damped resonance at 500 rad/s.
def ISSUE_CONFIG(K):
    return elbow_toml(K=K)


def _issue_cfg(tmp_path, K):
    p = tmp_path / f"issue12_K{K}.toml"
    p.write_text(ISSUE_CONFIG(K))
    return load_config(p)


def _dense_issue_ratio(K, w):
    """|G_e H1 S_h| / |1 + S_eh S_h + S_en E_n| (Part I ineq. 34, H2 = 0) written out by hand with
    numpy from the config's numbers, independent of strongarm's transfer-function algebra.

    S_h of the servo-reflex arm (Gadi et al. eqs 3-7, theta_vd = 0):
    D = J s^2 + B s + K + la^2 E + K (Gp e^{-s d1} + Gv s e^{-s d2}),  S_h = E (1 - la^2 E / D).
    E_n of the lifted mass at y0 = 0: m l^2 s^2 (its gravity stiffness m g l sin(y0) is 0).
    """
    s = 1j * w
    pv = np.polyval
    motor = pv([0.0004, 0.016, 1.0, 0.0], s)
    G_e = pv([0.00066666667, 0.02], s) / motor
    S_eh = S_en = 0.01 / motor
    J, B, Gp, Gv, E, la, d1, d2 = 0.05, 1.5, 3.0, 0.05, 2000.0, 1.0, 0.03, 0.03
    D = J * s**2 + B * s + K + la**2 * E + K * (Gp * np.exp(-s * d1) + Gv * s * np.exp(-s * d2))
    S_h = E * (1.0 - la**2 * E / D)
    E_n = 2.0 * 0.3**2 * s**2
    H1 = pv([0.3, 150.0, 75000.0], s) / pv([1.0, 0.5, 250000.0], s)
    return np.abs(G_e * H1 * S_h) / np.abs(1.0 + S_eh * S_h + S_en * E_n)


@pytest.mark.parametrize("K", [5.0, 10.0, 15.0])
def test_issue_config_small_gain_does_not_hold(tmp_path, K):
    """The loop is unstable (a root near +0.96 +- 500j); the H1 resonance at 500 rad/s puts the
    sup of LHS/RHS near 4.8.  Before the fix the grid stopped at 100 rad/s: 'HOLDS, 0.6 at 0'."""
    sys_ = build_system(_issue_cfg(tmp_path, K))
    r = SG.small_gain(sys_)
    assert not r.inequality_holds and not r.holds
    w = np.logspace(-3, 6, 3_000_001)  # 3e-6 decades: 0.0035 rad/s at 500 rad/s
    dense = _dense_issue_ratio(K, w)
    i = int(np.argmax(dense))
    assert dense[i] > 1.0
    # the refined supremum can only be above any sampled value, and near the densest one
    assert r.worst_ratio >= dense[i] * (1 - 1e-9)
    assert r.worst_ratio == pytest.approx(dense[i], rel=1e-4)
    assert r.worst_frequency_rad_s == pytest.approx(w[i], rel=1e-4)


def test_grid_reaches_every_block_and_delay_scale(tmp_path):
    """The grid spans two decades beyond the resonance of H1 and beyond 1/d of each delay, and holds
    points within a fraction of the damping bandwidth of the 500 rad/s resonance."""
    sys_ = build_system(_issue_cfg(tmp_path, 10.0))
    r = SG.small_gain(sys_)
    assert r.omega[-1] >= 100 * 500.0 * (1 - 1e-12) and r.omega[-1] >= 100 / 0.03
    zeta_w0 = 0.25  # H1 = ... / (s^2 + 0.5 s + 250000)
    assert np.min(np.abs(r.omega - 500.0)) < 0.3 * zeta_w0


def test_limit_at_zero_expands_the_delays():
    from strongarm.analysis import _freqgrid as FG

    """(tau s - 1 + e^{-s tau}) / s^2 -> tau^2 / 2 as s -> 0, although the delay-free parts of the
    numerator cancel to a lower order than the polynomial coefficients suggest."""
    tau = 0.2
    num = QPoly({(0,): [tau, -1.0], (1,): [1.0]}, names=("d",))
    den = QPoly([1.0, 0.0, 0.0])
    assert FG.limit_at_zero(num, den, {"d": tau}) == pytest.approx(tau**2 / 2, rel=1e-9)
    w = 1e-4
    direct = abs(num(np.array([1j * w]), {"d": tau})[0] / den(np.array([1j * w]))[0])
    assert direct == pytest.approx(tau**2 / 2, rel=1e-3)


def test_limit_at_infinity_with_delays():
    """Equal degrees: the limit superior is the sup of the leading exponential sums."""
    from strongarm.analysis import _freqgrid as FG

    one = QPoly([1.0])
    # 1 + 0.5 e^{-s d}: limsup 1.5
    q = QPoly({(0,): [1.0], (1,): [0.5]}, names=("d",))
    v, _ = FG.limit_at_infinity(q, one, {"d": 0.03})
    assert v == pytest.approx(1.5, rel=1e-9)
    # incommensurate delays: the phases fill the torus, limsup = 1 + 0.5 + 0.3
    q2 = QPoly({(0, 0): [1.0], (1, 0): [0.5], (0, 1): [0.3]}, names=("d1", "d2"))
    v2, notes = FG.limit_at_infinity(q2, one, {"d1": 1.0, "d2": math.sqrt(2.0)})
    assert v2 == pytest.approx(1.8, rel=1e-3) and any("torus" in n for n in notes)
    # d1 = d2: the two delay terms cancel on the actual trajectory (the torus would say 2.0)
    q3 = QPoly({(0, 0): [1.0], (1, 0): [0.5], (0, 1): [-0.5]}, names=("d1", "d2"))
    v3, _ = FG.limit_at_infinity(q3, one, {"d1": 0.03, "d2": 0.03})
    assert v3 == pytest.approx(1.0, rel=1e-12)
    # d1 = 2 d2 (commensurate): 1 + 0.5 e^{-2 s d} + 0.5 e^{-s d}, max 2 at phase 0
    q4 = QPoly({(0, 0): [1.0], (1, 0): [0.5], (0, 1): [0.5]}, names=("d1", "d2"))
    v4, notes4 = FG.limit_at_infinity(q4, one, {"d1": 0.06, "d2": 0.03})
    assert v4 == pytest.approx(2.0, rel=1e-9) and any("period" in n for n in notes4)
    # lower degree above: 0; higher: inf
    assert FG.limit_at_infinity(q, QPoly([1.0, 1.0]), {"d": 0.03})[0] == 0.0
    assert FG.limit_at_infinity(QPoly({(0,): [1.0, 0.0], (1,): [1.0]}, names=("d",)), one, {"d": 0.03})[0] == math.inf


def test_analyze_issue_config_reports_no_small_gain_pass(tmp_path):
    a = analyze(_issue_cfg(tmp_path, 10.0), include_variants=False)
    assert not a.stability.stable
    assert not a.small_gain.holds


def test_contradictory_verdicts_raise(tmp_path, monkeypatch):
    """A sufficient condition that holds on an unstable system is an internal error, never output."""
    from strongarm.errors import InternalError

    cfg = _issue_cfg(tmp_path, 10.0)
    real = SG.small_gain

    def lying(system, omega=None):
        r = real(system, omega)
        return replace(r, holds=True, inequality_holds=True, premise_holds=True, worst_ratio=0.5)

    monkeypatch.setattr(SG, "small_gain", lying)
    with pytest.raises(InternalError, match="small-gain condition holds .* unstable root"):
        analyze(cfg, include_variants=False)


def test_cli_exits_nonzero_with_one_line_on_contradiction(tmp_path):
    cfg = tmp_path / "issue.toml"
    cfg.write_text(ISSUE_CONFIG(10.0))
    code = (
        "import sys, dataclasses\n"
        "import strongarm.analysis.small_gain as SG\n"
        "real = SG.small_gain\n"
        "SG.small_gain = lambda s, omega=None: dataclasses.replace(real(s, omega), holds=True)\n"
        "from strongarm.cli import main\n"
        f"sys.exit(main(['analyze', {str(cfg)!r}]))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 1
    assert "Small-gain" not in p.stdout and "HOLDS" not in p.stdout
    lines = p.stderr.strip().splitlines()
    assert len(lines) == 1 and "internal error" in lines[0] and "contradictory verdicts" in lines[0]


def _iv(lo, hi, holds=True):
    return SimpleNamespace(range=(lo, hi) if holds else None, holds_at_value=holds)


def _analysis(**kw):
    base = dict(stability=SimpleNamespace(stable=True, rightmost_root=complex(-1.0, 0.0)), small_gain=None,
                small_gain_range=None, exact_range=None, gain="compensator.Kh", variants={}, delay=None,
                stable_intervals=None)
    base.update(kw)
    return SimpleNamespace(**base)


def test_small_gain_interval_must_lie_inside_the_exact_one():
    from strongarm.analysis.consistency import contradictions

    assert contradictions(_analysis(small_gain_range=_iv(0.0, 52.0), exact_range=_iv(0.0, 81.0))) == []
    bad = contradictions(_analysis(small_gain_range=_iv(0.0, 90.0), exact_range=_iv(0.0, 81.0)))
    assert len(bad) == 1 and "not inside" in bad[0]
    bad = contradictions(_analysis(small_gain_range=_iv(0.0, None), exact_range=_iv(0.0, 81.0)))
    assert len(bad) == 1
    unstable = SimpleNamespace(stable=False, rightmost_root=complex(0.5, 3.0))
    bad = contradictions(_analysis(stability=unstable, small_gain_range=_iv(0.0, 10.0),
                                   exact_range=_iv(None, None, holds=False)))
    assert len(bad) == 1 and "not stable" in bad[0]
    # an interval computed from a verdict unlike the report's own
    bad = contradictions(_analysis(exact_range=_iv(None, None, holds=False)))
    assert len(bad) == 1 and "the roots say the opposite" in bad[0]


def test_variants_and_delay_study_are_cross_checked():
    from strongarm.analysis.consistency import contradictions

    unstable = SimpleNamespace(stable=False, rightmost_root=complex(0.5, 3.0))
    bad = contradictions(_analysis(variants={"v": dict(stable=False, small_gain_holds=True)}))
    assert len(bad) == 1 and "variant v" in bad[0]
    delay = dict(complete=True, configured_delays_s={"d1": 0.1, "d2": 0.1}, horizon_s=1.0,
                 stable_intervals_s=[[0.0, 0.16]])
    assert contradictions(_analysis(delay=delay)) == []
    bad = contradictions(_analysis(stability=unstable, delay=delay))
    assert len(bad) == 1 and "equal-delay study" in bad[0]


def test_small_gain_interval_inside_the_exact_one_with_delays(tmp_path):
    """The issue's config with a well-damped H1 (zeta = 0.5): stable, and the small-gain condition
    holds.  Its interval of human.K must lie inside the exact stable one; before the fix the grid
    (0.01..100 rad/s) missed the ratio's rise near 263 rad/s and gave K < 105.2 against an exact
    K < 103.56."""
    from strongarm.analysis.consistency import interval_inside
    from strongarm.analysis.exact import stable_interval

    p = tmp_path / "damped.toml"
    p.write_text((ISSUE_CONFIG(10.0)).replace("den = [1.0, 0.5, 250000.0]", "den = [1.0, 500.0, 250000.0]"))
    cfg = load_config(p)
    exr = stable_interval(cfg, "human.K")
    sgr = SG.small_gain_interval(cfg, "human.K")
    assert exr.range is not None and sgr.range is not None
    assert interval_inside(sgr.range, exr.range), (sgr.range, exr.range)
    # at the small-gain end the sup ratio is 1 (to the interval's tolerance)
    end = SG.small_gain(build_system(cfg.with_value("human.K", sgr.range[1])))
    assert end.worst_ratio == pytest.approx(1.0, abs=1e-6)
