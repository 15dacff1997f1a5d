"""Issue 12 items 4, 9, 10: the sampled loop's gain range both ways, a measured force that
responds instantly to the command (an impedance arm with inertia on a velocity G_e), and
sampling with reflex delays."""

import json
import math

import numpy as np
import pytest

from strongarm.analysis import exact
from strongarm.analysis.gain_range import factor_range
from strongarm.analysis.sampled import sampled_stability
from strongarm.cli import main
from strongarm.config import build_system, load_config, load_example
from strongarm.sim.engine import simulate
from strongarm.sim.inputs import parse_spec
from strongarm.sim.model import Limits, build_sim_model
from strongarm.sim.run import simulate_config

from elbow import RESONANT_H1, elbow_toml

# the elbow device of issue 12 item 1: a velocity-controlled DC motor given as transfer functions
SIMULATION = '[simulation]\nduration = 3.0\ninput = { kind = "step", amp = 1.0, rise = 0.2 }\n'
IMPEDANCE = 'type = "impedance"\nS_h = { num = [0.05, 1.5, 10.0], den = [1.0] }'
SERVO_REFLEX = ('type = "servo_reflex"\nJ = 0.05\nB = 1.5\nK = 10.0\nGp = 3.0\nGv = 0.05\nE = 2000.0\nla = 1.0\n'
                "d1 = 0.03\nd2 = 0.03")


def elbow(tmp_path, human, factor=1.0, name="elbow.toml"):
    p = tmp_path / name
    p.write_text(elbow_toml(human=human, H1=[c * factor for c in RESONANT_H1], title="Elbow assist", simulation=SIMULATION))
    return p


def cli(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


# ------------------------------------------------------------------ item 4: the factor's whole range
def test_factor_range_finds_every_window_to_its_tolerance():
    """A margin stable on (0, 1e-11), (0.5, 3) and (1e5, inf): every boundary, both ways."""
    edges = [1e-11, 0.5, 3.0, 1e5]

    def margin(k):
        if k == 0:
            return -1.0
        x = math.log(k)
        s = np.prod([x - math.log(e) for e in edges])
        return -s  # negative (stable) below 1e-11, on (0.5, 3) and above 1e5

    r = factor_range(margin)
    assert r.stable_at_one and r.lower == pytest.approx(0.5, rel=1e-10) and r.upper == pytest.approx(3.0, rel=1e-10)
    assert len(r.intervals) == 3
    assert r.intervals[0][0] == 0.0 and r.intervals[0][1] == pytest.approx(1e-11, rel=1e-10)
    assert r.intervals[2][0] == pytest.approx(1e5, rel=1e-10) and r.intervals[2][1] is None
    assert any("can be missed" in n for n in r.notes)


def test_gain_margin_at_a_huge_gain_is_searched_downwards(part2):
    """K_h = 1e12: unstable at the configured command, stable below about 1e-10 of it (the
    exact K_h boundary over 1e12); it used to say 'none (unstable at any gain)'."""
    cfg = part2.with_value("compensator.Kh", 1e12)
    r = sampled_stability(build_system(cfg), 1e-3)
    assert not r.stable
    kh = exact.stable_interval(part2, "compensator.Kh").range[1]
    lo, hi = r.continuous_stable_factors[0]
    assert lo == 0.0 and hi == pytest.approx(kh / 1e12, rel=1e-6)
    lo, hi = r.stable_factors[0]
    assert lo == 0.0 and 0.5 * kh / 1e12 < hi < kh / 1e12
    # the located boundary is a change of the sampled verdict (eigenvalues either side)
    below = sampled_stability(build_system(part2.with_value("compensator.Kh", 1e12 * hi * (1 - 1e-6))), 1e-3)
    above = sampled_stability(build_system(part2.with_value("compensator.Kh", 1e12 * hi * (1 + 1e-6))), 1e-3)
    assert below.stable and not above.stable


def test_factor_search_stops_where_round_off_decides(part1):
    """Part I's continuous loop stays stable as the command grows; at factors where the loop
    matrix's norm puts the eigenvalues nearest the axis within round-off of it the search stops
    and says so, rather than reporting a round-off boundary as a gain margin."""
    r = sampled_stability(build_system(part1), 1e-3)
    assert r.continuous_gain_margin is None and r.continuous_stable_factors == ((0.0, None),)
    assert 1e6 < r.continuous_factor_search_max < 1e16
    assert any("within round-off" in n and "continuous" in n for n in r.notes)
    assert r.gain_margin == pytest.approx(4.0558, rel=1e-4)  # the sampled loop's real margin


def test_gain_margin_text_gives_the_stable_range(capsys):
    code, out, err = cli(capsys, "analyze", "kazerooni_part2", "--set", "compensator.Kh=1e12", "--rate", "1000",
                         "--no-variants")
    assert code == 0, err
    line = next(ln for ln in out.splitlines() if "gain margins" in ln)
    assert "unstable at k = 1; stable for 0 < k < 1.17" in line
    assert "unstable at any gain" not in out
    code, out, err = cli(capsys, "analyze", "kazerooni_part2", "--rate", "1000", "--no-variants", "--json")
    d = json.loads(out)["sampled"]
    assert d["gain_margin_lower"] == 0.0 and d["gain_margin"] > 1 and d["stable_factors"][0][0] == 0.0


# ------------------------------------------------------- item 9: the impedance arm with inertia at 1 kHz
def test_impedance_arm_with_inertia_is_analysed_at_1khz(tmp_path, capsys):
    p = elbow(tmp_path, IMPEDANCE)
    for extra in ([], ["--set", "simulation.computation_delay=true"]):
        code, out, err = cli(capsys, "analyze", p, "--rate", "1000", "--json", *extra)
        assert code == 0, err
        d = json.loads(out)
        assert d["sampled"] is not None and d["sampled"]["stable"] is True
        assert d["sampled"]["computation_delay"] is bool(extra)
        assert any("responds instantly" in n and "held from the previous sample" in n for n in d["notes"])


def test_impedance_arm_simulates_and_exports_at_1khz(tmp_path, capsys):
    p = elbow(tmp_path, IMPEDANCE)
    # the gravity load makes the run nonlinear, so the run alone decides: its slowest mode decays at
    # about 0.19 1/s, and 3 time constants need about 16 s (the 3 s manoeuvre leaves it undecided)
    long = ["--set", "simulation.duration=20.0"]
    code, out, err = cli(capsys, "simulate", p, "--Ts", "0.001", "--json", *long)
    assert code == 0, err
    assert json.loads(out)["bounded"] is True
    for i, extra in enumerate(([], ["--set", "simulation.computation_delay=true"])):
        code, out, err = cli(capsys, "export-c", p, "-o", tmp_path / f"out{i}", *long, *extra)
        assert code == 0, err
        assert (tmp_path / f"out{i}" / "strongarm_design.h").exists()
    # a strictly proper H1 (the exported D is 0)
    q = tmp_path / "proper.toml"
    q.write_text(p.read_text().replace("num = [0.3, 150.0, 75000.0]", "num = [150.0, 75000.0]"))
    code, out, err = cli(capsys, "export-c", q, "-o", tmp_path / "out_proper", *long)
    assert code == 0, err


@pytest.mark.parametrize("cd", [False, True])
def test_instant_feedthrough_sampled_verdict_matches_simulation(tmp_path, cd):
    """H1 scaled 45x (stable) and 60x (unstable at the Nyquist frequency: the command sees its own
    previous value through the arm's inertia): the sampled analysis against the simulator."""
    for factor, dur in ((45.0, 8.0), (60.0, 0.5)):
        cfg = load_config(elbow(tmp_path, IMPEDANCE, factor, f"f{factor}.toml"),
                          sets=[f"simulation.computation_delay={str(cd).lower()}"])
        r = sampled_stability(build_system(cfg), 1e-3, computation_delay=cd)
        run = simulate_config(cfg, duration=dur, Ts=1e-3, input_spec="step:amp=1,rise=0.05")
        s = run.summary
        assert s["bounded"] is r.stable
        if r.stable:
            assert s["growth_rate_per_s"] == pytest.approx(r.rightmost_root.real, rel=0.05)
        else:
            # the alternating mode, sample by sample: the growth of the command's changes
            u = np.asarray(run.result.signals["u_e"])
            du = np.abs(np.diff(u))
            k = np.arange(du.size)
            late = k > du.size // 2
            rate = np.polyfit(k[late] * 1e-3, np.log(du[late]), 1)[0]
            assert abs(r.rightmost_root.imag) == pytest.approx(math.pi / 1e-3)
            assert rate == pytest.approx(r.rightmost_root.real, rel=1e-2)


@pytest.mark.parametrize("engine", ["python", "native"])
def test_continuous_controller_with_limits_solves_the_algebraic_loop(tmp_path, engine):
    """Limits that never bind cut the controller out of the plant: the run must equal the uncut
    one (the solved loop u = (cC xc + cD m) / (1 - cD Dm)); binding limits hold exactly."""
    sy = build_system(load_config(elbow(tmp_path, IMPEDANCE)))
    inp = parse_spec("step:amp=1,rise=0.2", "--input")
    ref = simulate(build_sim_model(sy), inp, duration=2.0, dt=2.5e-4)
    cut = simulate(build_sim_model(sy, limits=Limits(hi=1e9)), inp, duration=2.0, dt=2.5e-4, engine=engine)
    for k in ("y_e", "f_eh", "u_e"):
        a, b = np.asarray(ref.signals[k]), np.asarray(cut.signals[k])
        assert np.max(np.abs(a - b)) <= 1e-9 * np.max(np.abs(a)), k
    sat = simulate(build_sim_model(sy, limits=Limits(hi=1.0, rate=20.0)), inp, duration=2.0, dt=1e-3, engine=engine)
    u = np.asarray(sat.signals["u_e"])
    assert np.max(u) == pytest.approx(1.0) and np.max(np.abs(np.diff(u))) <= 20.0 * 1e-3 * (1 + 1e-9)


def test_continuous_limits_refuse_only_the_ill_posed_loop(tmp_path, capsys):
    p = elbow(tmp_path, IMPEDANCE, factor=-45.0)  # cD Dm > 1: the limited loop has no unique solution
    code, out, err = cli(capsys, "simulate", p, "--set", "simulation.limits.command_max=5")
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "no unique solution" in err and "--Ts" in err
    code, out, err = cli(capsys, "simulate", elbow(tmp_path, IMPEDANCE), "--set", "simulation.limits.command_max=5")
    assert code == 0, err


def test_analyze_rate_exits_2_where_the_sampled_analysis_is_refused(tmp_path, capsys):
    p = elbow(tmp_path, SERVO_REFLEX)
    code, out, err = cli(capsys, "analyze", p, "--rate", "20000")
    assert code == 2 and len(err.strip().splitlines()) == 1 and err.startswith("strongarm: error: --rate:")


# --------------------------------------------------------------- item 10: sampling with reflex delays
def _mode_growth(t, s, w, t0):
    """Growth rate (1/s) of the component of ``s`` at ``w`` rad/s: local Fourier amplitude over
    windows of 10 periods, log fitted by a line."""
    m = t >= t0
    t, s = t[m], s[m]
    L = 10 * 2 * math.pi / w
    centres, amps = [], []
    a = t[0]
    while a + L <= t[-1]:
        k = (t >= a) & (t < a + L)
        ss = s[k] - s[k].mean()
        amps.append(abs(np.sum(ss * np.exp(-1j * w * t[k]))) / k.sum())
        centres.append(a + L / 2)
        a += L
    return np.polyfit(centres, np.log(amps), 1)[0]


@pytest.mark.parametrize("delays", [(0.03, 0.03), (0.0303, 0.0317)])
def test_reflex_delays_sampled_growth_matches_simulation_both_sides(tmp_path, delays):
    """Servo-reflex arm (30 ms delays; whole and fractional multiples of the sub-step) at 1 kHz:
    H1 scaled 0.15 (stable) and 0.35 (unstable at 500 rad/s); the stable range of the factor
    ends between them."""
    rates = []
    for factor in (0.15, 0.35):
        sy = build_system(load_config(elbow(tmp_path, SERVO_REFLEX, factor, f"sr{factor}.toml"),
                                      sets=[f"human.d1={delays[0]}", f"human.d2={delays[1]}"]))
        r = sampled_stability(sy, 1e-3)
        model = build_sim_model(sy, Ts=1e-3, linear=True)
        kick = parse_spec("pulses:amp=1,width=0.004,period=100,count=1,rise=0.001", "--input")
        res = simulate(model, kick, duration=8.0, dt=5e-4, initial="rest")
        g = _mode_growth(res.t, np.asarray(res.signals["u_e"]), r.rightmost_root.imag, 1.0)
        assert g == pytest.approx(r.rightmost_root.real, abs=0.002)
        assert r.stable is (factor < 0.2)
        assert r.spectral_radius_error < 1e-6
        rates.append(r)
    hi = rates[0].gain_margin
    assert 0.35 / 0.15 > hi > 1.0  # the boundary lies between the two factors


def test_reflex_delays_lifting_converges_to_second_order_and_to_the_continuous_root(tmp_path):
    from strongarm.analysis.sampled import _lifted_parts, _radius

    sy = build_system(load_config(elbow(tmp_path, SERVO_REFLEX)))
    hidden = sy.hidden_integrators
    m = build_sim_model(sy, Ts=1e-3, linear=True)
    rho = [_radius(sum(_lifted_parts(m, q)[:2]), hidden)[0] for q in (1, 2, 4)]
    ratio = (rho[1] - rho[0]) / (rho[2] - rho[1])
    assert 3.0 < ratio < 5.0  # second order in the sub-step
    # a second method: as Ts -> 0 the sampled root tends to the continuous one (spectral method
    # on the delay equation), first order in Ts (the hold's half-sample lag)
    cont = exact.stability(sy).rightmost_root
    errs = [abs(sampled_stability(sy, Ts).rightmost_root - cont) for Ts in (1e-3, 2.5e-4)]
    assert errs[1] < errs[0] / 3.0 and errs[1] < 0.2


def test_lifting_a_delay_free_plant_is_the_exact_zoh_loop(part2):
    """No delays: the lifted plant (delay line of the measured signals only) is the exact ZOH
    discretisation, whatever the sub-steps."""
    from strongarm.analysis.sampled import _lifted_parts, _loop_parts, _radius

    m = build_sim_model(build_system(part2), Ts=1e-3, linear=True)
    h = build_system(part2).hidden_integrators
    ref = _radius(sum(_loop_parts(m)), h)[0]
    for q in (1, 3):
        assert _radius(sum(_lifted_parts(m, q)[:2]), h)[0] == pytest.approx(ref, rel=1e-10)


def test_gadi_with_delays_is_analysed_sampled():
    """It used to be refused ('does not handle reflex delays')."""
    sys_ = build_system(load_example("gadi2013", sets=["human.d1=0.1", "human.d2=0.1"]))
    r = sampled_stability(sys_, 1e-3)
    cont = exact.stability(sys_).rightmost_root
    assert r.stable is (cont.real < 0) or abs(cont.real) < 0.05
    assert abs(r.rightmost_root.real - cont.real) < 0.05 * max(1.0, abs(cont))
    assert any("reflex delays" in n for n in r.notes)


@pytest.mark.parametrize("cd", [False, True])
def test_impedance_arm_runtime_in_the_loop_equals_the_simulator(tmp_path, cd):
    """The exported C runtime, driving the plant at 1 kHz, gives the simulator's sampled run: both
    measure before the sample's command is applied."""
    from strongarm import cosim
    from strongarm.export import design_from_config

    cfg = load_config(elbow(tmp_path, IMPEDANCE),
                      sets=[f"simulation.computation_delay={str(cd).lower()}", 'simulation.initial="rest"',
                            "simulation.duration=40.0"])  # the run must show itself bounded (3 time constants)
    d = design_from_config(cfg, 1000.0)
    proof = d.runtime_config(cosim.transparent_overrides(d.runtime_config()))
    prep = cosim.prepare(cfg, 1000.0)
    ref = cosim.reference_run(prep)
    loop, _, _ = cosim.runtime_run(prep, proof)
    for k, v in ref.signals.items():
        v = np.asarray(v)
        assert np.max(np.abs(np.asarray(loop.signals[k]) - v)) <= 1e-9 * np.max(np.abs(v)), k


@pytest.mark.parametrize("cd", [False, True])
def test_impedance_arm_sampled_run_starts_at_rest(tmp_path, cd):
    """The equilibrium of the sampled loop: the held command is the computed one, and the
    measured force contains its instantaneous part; a constant input leaves the device at rest
    with the continuous loop's command."""
    sy = build_system(load_config(elbow(tmp_path, IMPEDANCE)))
    inp = parse_spec("constant:value=2", "--input")
    cont = simulate(build_sim_model(sy, linear=True), inp, duration=0.5, dt=1e-3)
    samp = simulate(build_sim_model(sy, Ts=1e-3, linear=True, computation_delay=cd), inp, duration=0.5, dt=1e-3)
    u = np.asarray(samp.signals["u_e"])
    assert np.max(np.abs(np.asarray(samp.signals["v_e"]))) < 1e-12
    assert np.max(np.abs(u - cont.signals["u_e"][0])) < 1e-12 * abs(u[0])
