"""Robust design (issue 8): complex pole/zero pairs as design variables, the delay-box margin found by
root-finding, and the nearest-key suggestion of the design's key parsers."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import brentq

from strongarm.analysis import analyze
from strongarm.analysis.delays import stable_square, two_delay_map
from strongarm.analysis.exact import stability, stable_interval
from strongarm.config import build_system, load_config
from strongarm.design.builder import Builder
from strongarm.design.objectives import Static
from strongarm.design.requirements import BOX_SCALE_TOL, DelayBox, Stability
from strongarm.design.search import Problem, robust_search
from strongarm.design.uncertainty import UncertaintySet
from strongarm.design.variables import apply_design, configured_value, parse_tune
from strongarm.errors import ConfigError, ModelError

DATA = Path(__file__).parent / "data"
SIM = """
[simulation]
duration = 4.0
dt = 0.001
input = { kind = "pulses", amp = 3.0, t0 = 0.5, width = 1.0, period = 2.0, count = 1, rise = 0.3 }
"""


def _config(tmp_path, h1: str, name="pair.toml"):
    """Part II (strut) with the compensator ``H1 = h1`` and a manoeuvre to simulate."""
    lines = (DATA / "design_leadlag.toml").read_text().splitlines()
    text = "\n".join(f"H1 = {h1}" if ln.startswith("H1 =") else ln for ln in lines) + "\n" + SIM
    p = tmp_path / name
    p.write_text(text)
    return load_config(p)


PAIR = "{ zeros = [], poles = [[-10.0, 50.0], [-10.0, -50.0]], gain = 60000.0 }"


def _problem(cfg, tunes, reqs):
    b = Builder(cfg)
    return Problem(b, [parse_tune(t, cfg) for t in tunes], UncertaintySet(), Static(b), [r(b) for r in reqs], seed=0)


# ------------------------------------------------------------------ complex pairs
def test_pair_imaginary_part_optimum_equals_the_exact_stable_interval_end(tmp_path):
    """H1 = g / ((s - p)(s - conj p)), p = -10 + j im: tuning im moves den[2] = 100 + im^2 of the
    same compensator written as num/den, whose exact stable interval `analyze` gives."""
    cfg = _config(tmp_path, PAIR)
    nd = _config(tmp_path, "{ num = [60000.0], den = [1.0, 20.0, 2600.0] }", "nd.toml")
    iv = stable_interval(nd, "compensator.H1.den[2]")
    assert iv.end_kind[0] == "crossing"
    im_ref = math.sqrt(iv.range[0] - 100.0)
    prob = _problem(cfg, ["compensator.H1.poles[0].im=5:100"], [Stability])
    res = robust_search(prob, {"compensator.H1.poles[0].im": 50.0})
    assert res.converged
    im = res.design["compensator.H1.poles[0].im"]
    assert im == pytest.approx(im_ref, rel=1e-6)
    assert im >= im_ref * (1 - 1e-12)  # on the stable side (a smaller im gives more DC gain)
    poles = prob.builder.config(res.design, {}).raw["compensator"]["H1"]["poles"]
    assert poles == [[-10.0, im], [-10.0, -im]]
    assert stability(build_system(nd.with_value("compensator.H1.den[2]", 100.0 + im * im))).stable


def test_pair_natural_frequency_optimum_equals_the_root_of_the_rightmost_root(tmp_path):
    """Tuning wn at the configured damping: the optimum is where the rightmost closed-loop root of the
    num/den compensator s^2 + 2 zeta wn s + wn^2 crosses the imaginary axis (brentq, independent)."""
    cfg = _config(tmp_path, PAIR)
    nd = _config(tmp_path, "{ num = [60000.0], den = [1.0, 20.0, 2600.0] }", "nd.toml")
    zeta = 10.0 / math.hypot(10.0, 50.0)
    assert configured_value(cfg, "compensator.H1.poles[0].zeta") == pytest.approx(zeta, rel=1e-15)
    assert configured_value(cfg, "compensator.H1.poles[0].wn") == pytest.approx(math.hypot(10.0, 50.0), rel=1e-15)

    def abscissa(wn):
        c = nd.with_value("compensator.H1.den[1]", 2 * zeta * wn).with_value("compensator.H1.den[2]", wn * wn)
        return stability(build_system(c)).rightmost_root.real

    assert abscissa(15.0) > 0 > abscissa(50.0)
    ref = brentq(abscissa, 15.0, 50.0, xtol=1e-13)
    prob = _problem(cfg, ["compensator.H1.poles[0].wn=10:200"], [Stability])
    res = robust_search(prob, {"compensator.H1.poles[0].wn": 50.0})
    wn = res.design["compensator.H1.poles[0].wn"]
    assert wn == pytest.approx(ref, rel=1e-6)
    (re_, im), (re2, im2) = prob.builder.config(res.design, {}).raw["compensator"]["H1"]["poles"]
    assert (re2, im2) == (re_, -im) and re_ < 0 < im
    assert math.hypot(re_, im) == pytest.approx(wn, rel=1e-14) and -re_ / wn == pytest.approx(zeta, rel=1e-14)


def test_pair_coordinates_are_checked_and_applied_as_one_conjugate_pair(tmp_path):
    cfg = _config(tmp_path, "{ zeros = [[-3.0, 4.0], [-3.0, -4.0]], poles = [-1.0, [-10.0, 50.0], [-10.0, -50.0]], "
                            "gain = 60000.0 }")
    bad = {
        "compensator.H1.poles[2].wn=10:100": r"name a complex pair by its entry with the positive imaginary part: "
                                             r"compensator.H1.poles\[1\]",
        "compensator.H1.poles[1].wm=10:100": r"tuned by .wn, .zeta, .re or .im, got .wm",
        "compensator.H1.poles[1].zeta=0.1:1": r"0 < zeta < 1",
        "compensator.H1.poles[1].zeta=0:0.5": r"0 < zeta < 1",
        "compensator.H1.poles[1].re=-50:1": r"open left half-plane \(hi < 0\)",
        "compensator.H1.poles[1].im=0:10": r"leave the parameter's domain \(0, inf\)",
        "compensator.H1.poles[1]=-5:-1": r"is a complex pair \[re, im\]: tune it by compensator.H1.poles\[1\].wn",
        "compensator.H1.poles[0].wn=1:2": r"is a real entry \(-1\): tune it as compensator.H1.poles\[0\]=LO:HI",
        "compensator.H1.poles[3].wn=1:2": r"index 3 is out of range",
        "compensator.H1.zeros[0].zeta=-1:0.5": r"-1 < zeta < 1",
    }
    for text, msg in bad.items():
        with pytest.raises(ConfigError, match=msg):
            parse_tune(text, cfg)
    # a zero pair may cross into the right half-plane (a non-minimum-phase pair)
    v = parse_tune("compensator.H1.zeros[0].zeta=-0.5:0.9", cfg)
    assert not v.log
    # wn and zeta of one pair together, in either order; the other pole and the zeros untouched
    design = {"compensator.H1.poles[1].wn": 20.0, "compensator.H1.poles[1].zeta": 0.6,
              "compensator.H1.zeros[0].zeta": -0.5, "compensator.H1.poles[0]": -2.0}
    outs = []
    for d in (design, dict(reversed(list(design.items())))):
        raw = copy.deepcopy(cfg.raw)
        apply_design(raw, d)
        outs.append(raw["compensator"]["H1"])
    assert outs[0] == outs[1]
    h1 = outs[0]
    assert h1["poles"][0] == -2.0
    assert h1["poles"][1] == pytest.approx([-12.0, 16.0], rel=1e-15) and h1["poles"][2] == [h1["poles"][1][0],
                                                                                           -h1["poles"][1][1]]
    assert h1["zeros"][0] == pytest.approx([2.5, 5 * math.sqrt(0.75)], rel=1e-15)
    assert h1["zeros"][1] == [h1["zeros"][0][0], -h1["zeros"][0][1]]
    assert cfg.raw["compensator"]["H1"]["poles"][1] == [-10.0, 50.0]  # the base config is not modified
    # one pair is tuned by wn/zeta or by re/im, never by a mix
    b = Builder(cfg)
    with pytest.raises(ConfigError, match=r"compensator.H1.poles\[1\]: a complex pair is tuned by .wn/.zeta or by "
                                          r".re/.im, not by both"):
        b.config({"compensator.H1.poles[1].wn": 20.0, "compensator.H1.poles[1].re": -5.0}, {})


def test_cli_design_of_a_pole_pair_is_conjugate_stable_and_reverified(tmp_path):
    """`strongarm design` with a tuned pole pair: the written config's poles are the designed pair,
    conjugate and in the open left half-plane; `analyze` takes it as it is; the certificate
    re-verifies it (spectral roots and a simulation)."""
    cfg = _config(tmp_path, PAIR)
    out = tmp_path / "designed.toml"
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "design", cfg.source,
                        "--tune", "compensator.H1.poles[0].wn=10:200", "--tune", "compensator.H1.poles[0].zeta=0.2:0.9",
                        "--json", "-o", str(out)], capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    wn, zeta = d["design"]["compensator.H1.poles[0].wn"], d["design"]["compensator.H1.poles[0].zeta"]
    assert 10.0 <= wn <= 200.0 and 0.2 <= zeta <= 0.9
    assert all(r["holds"] for r in d["requirements"])
    assert d["verified"]["spectral"]["unstable"] == 0
    assert d["verified"]["simulated"]["samples"] == 1 and d["verified"]["simulated"]["unstable"] == 0
    designed = load_config(str(out))
    (re_, im), (re2, im2) = designed.raw["compensator"]["H1"]["poles"]
    assert re2 == re_ and im2 == -im and re_ < 0 < im
    assert re_ == pytest.approx(-zeta * wn, rel=1e-14) and math.hypot(re_, im) == pytest.approx(wn, rel=1e-14)
    a = analyze(designed, include_variants=False)
    assert a.stability.stable
    assert a.amplification.static == pytest.approx(d["objective"]["value"], rel=1e-12)
    # it beats the configured pair, which is also stable
    b = Builder(cfg)
    assert stability(b.system({}, {})).stable and d["objective"]["value"] > Static(b).value({}, {})


# ------------------------------------------------------------------ delay box
def _dense_scale(m, D1, D2, n=20001, zooms=4):
    """min over the curves of max(d1/D1, d2/D2) by dense evaluation of each curve's exact
    parametrisation, zoomed about the best point (independent of the requirement's root-finding)."""
    best = math.inf
    for c in m.curves:
        tq = c._trace[3]
        lo, hi = float(tq[0]), float(tq[-1])
        for _ in range(zooms):
            t = np.linspace(lo, hi, n)
            with np.errstate(all="ignore"):
                d1, d2, _w = c.at_parameter(t)
                g = np.maximum(d1 / D1, d2 / D2)
            g = np.where(np.isfinite(g), g, np.inf)
            k = int(np.argmin(g))
            lo, hi = t[max(k - 1, 0)], t[min(k + 1, n - 1)]
        best = min(best, float(g[k]))
    return best


@pytest.mark.parametrize("KA,D1,D2", [(125.0, 0.05, 0.2), (60.0, 0.1, 0.3), (200.0, 0.08, 0.12), (125.0, 0.1, 0.1)])
def test_delay_box_margin_is_root_found_to_its_stated_tolerance(gadi, KA, D1, D2):
    b = Builder(gadi)
    req = DelayBox(b, D1=D1, D2=D2)
    design = {"controller.KA": KA}
    margin = req.evaluate(design, {})
    s = b.system(design, {})
    m = two_delay_map(s.force_characteristic, ("d1", "d2"), 2 * D1, 2 * D2, 300, region=False)
    ref = _dense_scale(m, D1, D2)
    assert ref < 2.0
    assert abs(margin - (ref - 1.0)) <= req.tolerance == BOX_SCALE_TOL
    lam, (d1, d2, w) = req.scale_of(design, {})
    assert margin == lam - 1.0
    # the point found lies on a crossing curve: P(jw; d1, d2) = 0, and max(d1/D1, d2/D2) = lambda
    P = s.force_characteristic
    size = max(abs(np.asarray(P.evaluate(1j * w, {"d1": 0.0, "d2": 0.0}))), 1.0)
    assert abs(complex(np.asarray(P.evaluate(1j * w, {"d1": d1, "d2": d2})))) <= 1e-8 * size
    assert max(d1 / D1, d2 / D2) == pytest.approx(lam, rel=1e-14)
    if D1 == D2:  # the square case: the existing stable-square analysis
        assert lam * D1 == pytest.approx(stable_square(m).d_s, rel=1e-9)


def test_certificate_states_the_delay_box_tolerance(gadi):
    from strongarm.design.certificate import certify

    b = Builder(gadi)
    prob = Problem(b, [parse_tune("controller.KA=1:300", gadi)], UncertaintySet(), Static(b),
                   [Stability(b), DelayBox(b, D1=0.05, D2=0.2)], seed=0)
    cert = certify(prob, {"controller.KA": 125.0}, verify=False)
    r = cert.requirements[1]
    assert r.tolerance == BOX_SCALE_TOL and cert.tolerances[r.name] == BOX_SCALE_TOL
    assert "Brent" in r.description and f"{BOX_SCALE_TOL:g}" in r.description
    assert r.margin == pytest.approx(0.7601726904605601 - 1.0, abs=1e-9)


def test_a_delay_box_whose_map_would_trace_more_than_its_bound_is_refused(gadi):
    """``max_points`` bounds one evaluation's map: the same box is measured with the bound above
    what its map traces, and refused (infeasible, counted; a one-line error from ``check``) with
    the bound below it."""
    from strongarm.design.requirements import REFUSED

    design = {"controller.KA": 125.0}
    s = Builder(gadi).system(design, {})
    m = two_delay_map(s.force_characteristic, ("d1", "d2"), 0.2, 0.4, 300, region=False)
    traced = sum(len(c.points) for c in m.curves)
    assert traced > 0
    roomy = DelayBox(Builder(gadi), D1=0.1, D2=0.2, max_points=10 * traced + 10_000)
    assert roomy.evaluate(design, {}) == pytest.approx(DelayBox(Builder(gadi), D1=0.1, D2=0.2).evaluate(design, {}))
    tight = DelayBox(Builder(gadi), D1=0.1, D2=0.2, max_points=traced // 2)
    assert tight.evaluate(design, {}) == REFUSED and tight.refused == 1
    with pytest.raises(ModelError) as e:
        tight.check(design, {})
    assert e.value.field == "--delay-box" and "twice the box" in str(e.value)

# ------------------------------------------------------------------ did you mean
def _cli(*args):
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "design", *args], capture_output=True, text=True,
                       timeout=300)
    return p.returncode, p.stdout, p.stderr


@pytest.mark.parametrize("args,expected", [
    (["--tune", "controller.KAA=1:2"], "--tune controller.KAA: unknown key (did you mean 'KA'?)"),
    (["--tune", "controler.KA=1:2"], "--tune controler.KA: unknown key controler (did you mean 'controller'?)"),
    (["--tune", "controller.KA=1:300", "--human", "human.KK=-10%:+10%"],
     "--human human.KK: unknown key (did you mean 'K'?)"),
    (["--tune", "controller.KA=1:300", "--human", "human.KK=1:2"], "--human human.KK: unknown key (did you mean 'K'?)"),
])
def test_cli_unknown_key_names_the_nearest_key(args, expected):
    code, out, err = _cli("gadi2013", *args)
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].endswith(expected), err


def test_unknown_people_column_and_pair_base_name_the_nearest_key(tmp_path, gadi):
    from strongarm.design.uncertainty import load_people

    csv = tmp_path / "people.csv"
    csv.write_text("human.KK\n4.0\n")
    with pytest.raises(ConfigError, match=r"^--people human.KK: unknown key \(did you mean 'K'\?\)$"):
        load_people(csv, gadi)
    cfg = _config(tmp_path, PAIR)
    with pytest.raises(ConfigError, match=r"unknown key compensator.H1.pols \(did you mean 'poles'\?\)$"):
        parse_tune("compensator.H1.pols[0].wn=10:100", cfg)
    with pytest.raises(ConfigError, match=r"^--tune controller.Zzzz: unknown key; this table takes KA, Kd, Kp$"):
        parse_tune("controller.Zzzz=1:2", gadi)


def test_the_abscissa_margin_applies_to_the_sampled_loop_too():
    """--abscissa SIGMA with --rate: the sampled requirement asks max|z| <= exp(-SIGMA Ts), so the design
    found is where the discrete loop's spectral radius equals exp(-SIGMA Ts), checked independently by
    sampled_stability at the designed gain."""
    import json as _json
    import math as _math

    from strongarm.analysis.sampled import sampled_stability
    from strongarm.cli import main as _main
    from strongarm.config import build_system as _build, load_example as _load

    sigma = 0.5
    import contextlib
    import io

    buf, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(buf), contextlib.redirect_stderr(err):
        code = _main(["design", "gadi2013", "--set", "human.d1=0.05", "--set", "human.d2=0.04", "--tune",
                      "controller.KA=1:300", "--rate", "1000", "--abscissa", str(sigma), "--seed", "1", "--json",
                      "--scheduler", "serial"])
    assert code == 0, err.getvalue()
    d = _json.loads(buf.getvalue())
    KA = d["design"]["controller.KA"]
    req = {r["name"]: r for r in d["requirements"]}
    name = next(n for n in req if n.startswith("sampled loop"))
    assert "exp(-0.5/1000)" in name and req[name]["holds"]
    cfg = _load("gadi2013", sets=["human.d1=0.05", "human.d2=0.04"])
    rho = sampled_stability(_build(cfg.with_value("controller.KA", KA)), 1e-3, margins=False).spectral_radius
    bound = _math.exp(-sigma * 1e-3)
    if abs(req[name]["margin"]) < 1e-6:  # the sampled requirement binds: |z| sits on the bound
        assert rho == pytest.approx(bound, abs=1e-7)
    assert rho <= bound + 1e-9
    # without the margin the same design problem gives a larger gain, on |z| = 1 or another bound
    rho_hi = sampled_stability(_build(cfg.with_value("controller.KA", KA * 1.02)), 1e-3, margins=False).spectral_radius
    assert rho_hi > bound or req[name]["margin"] > 1e-6
