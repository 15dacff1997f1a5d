"""Time-domain simulation: exactness, accuracy, agreement with the analyses, features, bad input."""

import math

import numpy as np
import pytest
import scipy.signal as ss

from strongarm import InputError
from strongarm.analysis import exact
from strongarm.analysis._spectral import rightmost_roots
from strongarm.config import build_system, load_example
from strongarm.sim.engine import simulate
from strongarm.sim.inputs import parse_spec
from strongarm.sim.model import build_sim_model
from strongarm.sim.run import simulate_config

PULSES = "pulses:amp=3,t0=0.5,width=2,period=4,count=2,rise=0.3"


def _maxrel(a, b):
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("name,variant", [("kazerooni_part2", "constrained"), ("kazerooni1990", None)])
def test_linear_delay_free_run_matches_lsim(name, variant):
    """Independent path: scipy's lsim (matrix exponential) of the closed-loop transfer function,
    on a 10x finer grid so its linear input interpolation is negligible.  Tolerance 2e-6 of the
    peak: RK4 at 1 ms on modes up to ~700 rad/s."""
    cfg = load_example(name, variant=variant)
    sys = build_system(cfg)
    run = simulate_config(cfg, input_spec=PULSES, duration=8.0)
    tf = np.arange(0, 8.0 + 1e-12, 1e-4)
    u = parse_spec(PULSES)(tf)
    for out in ("f_eh", "f_en", "y_e"):
        t = sys.closed_loop(out, "u_h")
        _, y, _ = ss.lsim((t.num.at_zero_delay(), t.den.at_zero_delay()), u, tf)
        assert _maxrel(run.result.signals[out], y[::10]) < 2e-6, out


@pytest.mark.parametrize("name,sets", [
    ("kazerooni_part2", []),                          # dt |lambda|max = 0.03
    ("kazerooni_part2", ["compensator.Kh=100"]),      # lightly damped
    ("gadi2013", ["human.d1=0.12", "human.d2=0.1"]),  # 0.08, with delays
    ("kazerooni1990", []),                            # 0.74: realisation poles at -742 rad/s
])
def test_halving_dt_changes_less_than_stated_bound(name, sets):
    """The engine's stated accuracy (engine docstring): halving dt changes every signal by less
    than (dt |lambda|max)^4 / 50 of its peak, and the notes say so when that exceeds 1e-6."""
    from strongarm.sim import engine

    cfg = load_example(name, sets=sets)
    ra = simulate_config(cfg, duration=6.0, dt=1e-3)
    b = simulate_config(cfg, duration=6.0, dt=5e-4).result
    lam = engine._fastest_mode(engine._Plant(ra.model, ra.input, None, None))
    bound = engine.accuracy_bound(lam, 1e-3)
    for k in ra.result.signals:
        if np.max(np.abs(b.signals[k])) > 0:
            assert _maxrel(ra.result.signals[k], b.signals[k][::2]) < bound, k
    assert any("fastest mode" in n for n in ra.result.notes) == (bound > 1e-6)


def test_batch_sub_steps_for_its_fastest_sample_and_judges_like_single_runs():
    """Realisation poles from 300 to 3000 rad/s: the stiffest sample sets the RK4 sub-steps of the
    whole batch, and each sample's verdict (periodic forcing: Part I pushes) is a single run's."""
    from strongarm.sim.batch import run_batch

    key = "compensator.realization.frequency_rad_s"
    cfg = load_example("kazerooni1990", sets=[f"{key}=300"])
    res = run_batch(cfg, 3, [f"{key}=300:3000"], seed=1, duration=10.0, record_every=1)
    for i in range(3):
        single = simulate_config(cfg.with_value(key, float(res.parameters[key][i])), duration=10.0).summary
        assert single["bounded"] is True and res.columns["bounded"][i] == 1.0
        assert res.columns["f_eh_peak"][i] == pytest.approx(single["signals"]["f_eh"]["peak"], rel=1e-6)


@pytest.mark.parametrize("Ts", [None, 2e-3])
def test_native_kernel_equals_python_loop(Ts):
    """Same operations in C and numpy; only the summation order of BLAS dot products can differ."""
    cfg = load_example("gadi2013", sets=["human.d1=0.15", "human.d2=0.12"])
    m = build_sim_model(build_system(cfg), Ts=Ts)
    h = parse_spec("smooth:to=0.5,t0=1,t1=3")
    a = simulate(m, h, duration=5.0, engine="python")
    b = simulate(m, h, duration=5.0, engine="native")
    assert "native" in b.method
    for k in a.signals:
        assert _maxrel(b.signals[k], a.signals[k]) < 1e-9, k


def test_growth_matches_rightmost_root_part2_gain():
    """Both sides of the K_h boundary (122): sign of the growth rate and frequency (2 %)."""
    base = load_example("kazerooni_part2")
    for Kh in (100.0, 140.0):
        cfg = base.with_value("compensator.Kh", Kh)
        r = exact.stability(build_system(cfg)).rightmost_root
        s = simulate_config(cfg, duration=30.0).summary
        assert math.copysign(1, s["growth_rate_per_s"]) == math.copysign(1, r.real)
        assert s["oscillation_frequency_rad_s"] == pytest.approx(abs(r.imag), rel=0.02)
        assert s["growth_rate_per_s"] == pytest.approx(r.real, rel=0.05)
        assert s["bounded"] == (r.real < 0)


@pytest.mark.parametrize("factor", [0.9, 1.1])
def test_growth_matches_rightmost_root_around_critical_delay(factor):
    d = factor * 0.159932515  # the critical delay for d1 = d2 (tests/reference: 0.159932515)
    cfg = load_example("gadi2013", sets=[f"human.d1={d}", f"human.d2={d}"])
    r = rightmost_roots(build_system(cfg).characteristic, {"d1": d, "d2": d}).roots[0]
    s = simulate_config(cfg, duration=20.0).summary
    assert math.copysign(1, s["growth_rate_per_s"]) == math.copysign(1, r.real)
    assert s["oscillation_frequency_rad_s"] == pytest.approx(abs(r.imag), rel=0.02)
    assert s["growth_rate_per_s"] == pytest.approx(r.real, rel=0.05)


@pytest.mark.parametrize("dt", [0.05, 0.04])
def test_no_frequency_from_a_recording_too_coarse_to_resolve_it(dt):
    """Gadi's rightmost pair is at 77.5 rad/s; a 50 ms record (Nyquist 62.8 rad/s) shows an alias."""
    cfg = load_example("gadi2013")
    w = abs(exact.stability(build_system(cfg)).rightmost_root.imag)
    assert w > math.pi / dt / 4
    s = simulate_config(cfg, dt=dt).summary
    assert s["oscillation_frequency_rad_s"] is None
    assert any("no oscillation frequency is reported" in n for n in s["notes"])


def test_digital_controller_converges_to_continuous():
    cfg = load_example("kazerooni_part2", variant="constrained")
    cont = simulate_config(cfg, duration=6.0).result.signals["f_en"]
    errs = []
    for Ts in (4e-3, 2e-3, 1e-3):
        dig = simulate_config(cfg, duration=6.0, Ts=Ts).result.signals["f_en"]
        errs.append(_maxrel(dig, cont))
    assert errs[0] > errs[1] > errs[2]  # first order in Ts (zero-order hold)
    assert errs[0] / errs[2] == pytest.approx(4.0, rel=0.25)


def test_sampling_changes_stability_near_the_boundary():
    """K_h just below the continuous boundary: a slow computer destabilises it.  (Rightmost root
    -0.122 /s: a run shows it bounded once its window holds 3 time constants, 40 s here.)"""
    cfg = load_example("kazerooni_part2").with_value("compensator.Kh", 115.0)
    assert simulate_config(cfg, duration=40.0).summary["bounded"]
    assert not simulate_config(cfg, duration=20.0, Ts=0.01).summary["bounded"]


def test_discretisations_against_scipy():
    from scipy.signal import cont2discrete

    from strongarm.sim.digital import discretize

    A = np.array([[-1.0, 2.0], [-3.0, -0.5]])
    B = np.array([[1.0], [0.5]])
    C = np.array([[1.0, -1.0]])
    D = np.array([[0.2]])
    Ts = 0.01
    z = discretize(A, B, C, D, Ts, "zoh")
    Ad, Bd, Cd, Dd, _ = cont2discrete((A, B, C, D), Ts, method="zoh")
    np.testing.assert_allclose(z.Ad, Ad, rtol=1e-13)
    np.testing.assert_allclose(z.Bd, Bd, rtol=1e-13)
    # Tustin: equal frequency responses (the realisations differ)
    t = discretize(A, B, C, D, Ts, "tustin")
    At, Bt, Ct, Dt, _ = cont2discrete((A, B, C, D), Ts, method="bilinear")
    for w in (0.3, 3.0, 30.0):
        zz = np.exp(1j * w * Ts)
        h1 = t.Cd @ np.linalg.solve(zz * np.eye(2) - t.Ad, t.Bd) + t.Dd
        h2 = Ct @ np.linalg.solve(zz * np.eye(2) - At, Bt) + Dt
        np.testing.assert_allclose(h1, h2, rtol=1e-12)
    # prewarping: exact match of the continuous response at the prewarp frequency
    wp = 50.0
    p = discretize(A, B, C, D, Ts, "tustin", prewarp_rad_s=wp)
    zz = np.exp(1j * wp * Ts)
    hd = p.Cd @ np.linalg.solve(zz * np.eye(2) - p.Ad, p.Bd) + p.Dd
    hc = C @ np.linalg.solve(1j * wp * np.eye(2) - A, B) + D
    np.testing.assert_allclose(hd, hc, rtol=1e-12)


def test_contact_is_lost_and_never_pulls():
    cfg = load_example("kazerooni_part2").with_value("environment", {"type": "contact", "C": 200.0, "K": 2100.0, "y_c": 0.0})
    run = simulate_config(cfg, input_spec="sine:amp=3,freq_hz=0.3", duration=8.0)
    y, fen = run.result.signals["y_e"], run.result.signals["f_en"]
    assert np.all(fen <= 1e-12)  # pushes, never pulls
    assert np.all(fen[y < -1e-6] == 0.0)  # out of contact: no force
    assert np.any(y < -1e-3) and np.any(fen < -1.0)  # both phases happen


def test_lifted_mass_gravity_is_nonlinear():
    """A mass on the position-controlled extender (Part I Fig. 4b): the load is m g l cos(y) at
    every instant (not its linearisation), and static balance at t = 0 holds it still."""
    env = {"type": "lifted_mass", "m": 0.05, "l": 36.0, "g": 386.1, "y0": 0.3}
    cfg = load_example("kazerooni1990").with_value("environment", env)
    run = simulate_config(cfg, input_spec="smooth:to=40,t0=0.5,t1=2.5", duration=4.0)
    r = run.result.signals
    mgl = 0.05 * 386.1 * 36.0
    assert abs(r["v_e"][0]) < 1e-12  # static balance
    # f_en = -m l^2 y'' - m g l cos(y): check the static part where the motion has stopped
    still = np.abs(np.gradient(r["v_e"], run.result.t)) < 1e-6
    assert np.any(still)
    np.testing.assert_allclose(r["f_en"][still], -mgl * np.cos(r["y_e"][still]), rtol=1e-6)
    assert np.ptp(r["y_e"]) > 0.05  # the lift moved the load through a visibly nonlinear range


def test_command_limits_hold():
    cfg = load_example("gadi2013").with_value("simulation.limits", {"command_max": 235.0, "rate_max": 400.0})
    run = simulate_config(cfg, duration=5.0)
    u = run.result.signals["F_A"]
    assert np.max(u) <= 235.0 + 1e-9
    assert np.max(np.abs(np.diff(u))) <= 400.0 * 1e-3 * (1 + 1e-9)


def test_replay_predicts_f_en_by_part2_eq15(tmp_path):
    """The recorded f_eh drives extender + environment; f_en follows Part II eq. 15."""
    cfg = load_example("kazerooni_part2", variant="constrained")
    t = np.arange(0, 6.0001, 0.001)
    feh = 2.0 * np.sin(2 * np.pi * 0.4 * t) ** 2
    f = tmp_path / "rec.csv"
    f.write_text("t,f_eh\n" + "\n".join(f"{a:.6f},{b:.12g}" for a, b in zip(t, feh)))
    run = simulate_config(cfg, replay=f, duration=6.0)
    sys = build_system(cfg)
    b = {k: v[0, 0] for k, v in sys.blocks.items()}
    ratio = -(b["E_n"] * b["S_eh"] + b["E_n"] * b["G_e"] * b["H1"]) / (1 + b["E_n"] * b["S_en"])
    _, y, _ = ss.lsim((ratio.num.at_zero_delay(), ratio.den.at_zero_delay()), feh, t)
    assert _maxrel(run.result.signals["f_en"], y) < 1e-4  # linear interpolation of the recording


@pytest.mark.parametrize("spec,needle", [
    ("bump:amp=1", "unknown input kind"),
    ("step:amp=x", "amp must be a number"),
    ("smooth:to=1,t0=2,t1=1", "t1 must be after t0"),
    ("pulses:amp=1,width=2,period=1,count=3", r"width \+ rise"),
])
def test_bad_input_specs(spec, needle):
    with pytest.raises(InputError, match=needle):
        parse_spec(spec)


@pytest.mark.parametrize("body,needle", [
    ("t,f_eh\n0,1\n0.1,x\n", "non-numeric"),
    ("t,f_eh\n0,1\n0.1,\n", "missing value"),
    ("t,f_eh\n0,1\n0.2,2\n0.1,3\n", "time does not increase"),
    ("t,force\n0,1\n0.1,2\n", "no column 'f_eh'"),
    ("t,f_eh\n0,1\n", "at least two rows"),
])
def test_bad_csv(tmp_path, body, needle):
    f = tmp_path / "r.csv"
    f.write_text(body)
    with pytest.raises(InputError, match=needle):
        simulate_config(load_example("kazerooni_part2", variant="constrained"), replay=f, duration=1.0)


def test_step_needs_a_rise_time_for_the_velocity_reflex():
    with pytest.raises(InputError, match="rise time"):
        simulate_config(load_example("gadi2013"), input_spec="step:amp=0.1,t0=1", duration=2.0)


def test_dt_checks():
    cfg = load_example("gadi2013", sets=["human.d1=0.0005", "human.d2=0.1"])
    with pytest.raises(InputError, match="smallest positive delay"):
        simulate_config(cfg, dt=1e-3, duration=1.0)
    with pytest.raises(InputError, match="sample time"):
        simulate_config(load_example("gadi2013"), dt=2e-3, Ts=1e-3, duration=1.0)
    with pytest.raises(InputError, match="whole multiple"):
        simulate_config(load_example("gadi2013"), dt=1e-3, Ts=2.5e-3, duration=1.0)
    with pytest.raises(InputError, match="must be > 0"):
        simulate_config(load_example("gadi2013"), duration=-1.0)


def test_batch_runs_and_matches_single_runs():
    from strongarm.sim.batch import run_batch

    cfg = load_example("gadi2013", sets=["human.d2=0.1"])
    res = run_batch(cfg, 6, ["human.K=30%", "human.d1=0.08:0.12"], seed=3, duration=6.0, record_every=1)
    for i in (0, 5):
        c = cfg.with_value("human.K", float(res.parameters["human.K"][i])).with_value("human.d1", float(res.parameters["human.d1"][i]))
        single = simulate_config(c, duration=6.0).summary
        assert res.columns["f_eh_final"][i] == pytest.approx(single["signals"]["f_eh"]["final"], rel=1e-10)
        assert res.columns["growth_rate_per_s"][i] == pytest.approx(single["growth_rate_per_s"], rel=1e-6)
        # a batch judges by the runs' own evidence, as a single run does before its root cross-check
        own = single["cross_check"]["run_verdict"] if single["cross_check"] else single["bounded"]
        b = res.columns["bounded"][i]
        assert (math.isnan(b) and own is None) or b == {True: 1.0, False: 0.0}.get(own)


@pytest.mark.parametrize("Ts", [None, 2e-3])
def test_adaptive_integrator_agrees_with_rk4(Ts):
    """Two integrators, one answer: DOP853 at rtol 1e-9 against RK4 at 1 ms (delay-free)."""
    cfg = load_example("kazerooni_part2", variant="constrained")
    a = simulate_config(cfg, duration=6.0, Ts=Ts, method="adaptive")
    b = simulate_config(cfg, duration=6.0, Ts=Ts)
    assert a.result.method == "adaptive"
    for k in a.result.signals:
        assert _maxrel(a.result.signals[k], b.result.signals[k]) < 1e-6, k


def test_adaptive_refuses_delays():
    from strongarm import NotSupportedError

    with pytest.raises(NotSupportedError, match="delay-free"):
        simulate_config(load_example("gadi2013", sets=["human.d1=0.1"]), method="adaptive", duration=1.0)


@pytest.mark.parametrize("args,needle", [
    (["simulate", "gadi2013", "--input", "wobble:amp=1"], "unknown input kind"),
    (["simulate", "gadi2013", "--dt", "0.002", "--Ts", "0.001"], "sample time"),
    (["simulate", "gadi2013", "--duration", "-3"], "--duration: must be > 0"),
    (["simulate", "gadi2013", "--set", "human.d1=0.0005"], "smallest positive delay"),
    (["simulate", "kazerooni_part2", "--replay", "missing.csv"], "CSV file not found"),
    (["simulate", "gadi2013", "--samples", "5"], "--spread"),
])
def test_simulate_cli_bad_input(tmp_path, args, needle):
    import subprocess
    import sys

    p = subprocess.run([sys.executable, "-m", "strongarm.cli", *args], capture_output=True, text=True, cwd=tmp_path)
    assert p.returncode == 2, p.stderr
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert len(lines) == 1 and needle in lines[0], p.stderr


def test_no_false_bounded_verdicts():
    """Found by review: a constant signal (the weight) or a short run never makes a run 'bounded'."""
    from strongarm.sim.batch import run_batch

    g = load_example("gadi2013")
    assert simulate_config(g, Ts=0.2).summary["bounded"] is False  # sampled at 5 Hz: diverges
    p2 = load_example("kazerooni_part2")
    assert simulate_config(p2.with_value("compensator.Kh", 200.0), duration=1.5).summary["bounded"] is not True
    res = run_batch(p2, 6, ["compensator.Kh=130:300"], duration=1.5)
    assert not np.any(res.columns["bounded"] == 1.0)
    assert simulate_config(p2.with_value("compensator.Kh", 200.0), duration=10.0).summary["bounded"] is False


def test_still_forced_stable_run_is_not_called_unbounded():
    s = simulate_config(load_example("kazerooni_part2"), duration=5.0,
                        input_spec="pulses:amp=3,t0=0.5,width=1,period=2,count=3,rise=0.2").summary
    assert s["bounded"] is not False
    # periodic forcing with three periods: a periodic steady state is recognised
    assert simulate_config(load_example("kazerooni1990"), duration=10.0).summary["bounded"] is True


@pytest.mark.parametrize("engine_name", ["python", "native-single", "native"])
def test_delays_of_one_to_three_steps_read_only_stored_history(engine_name):
    """A reflex delay of 1.5 and 2.5 steps: the interpolation stencil once reached the step being
    computed and read its history slot before it was stored (about 10 % off at d = 1.5 dt).  Every
    engine, and the lane kernel in a batch, must agree with a run at an eighth of the step (whose
    taps all lie in the past) to the RK4 accuracy at these rates (halving dt divides the error by 16)."""
    from strongarm.sim.batch import run_batch

    sets = ["human.d1=0.0015", "human.d2=0.0025"]
    cfg = load_example("gadi2013", sets=sets)
    m = build_sim_model(build_system(cfg))
    h = parse_spec("smooth:to=0.5,t0=0.2,t1=1")
    ref = simulate(m, h, duration=2.0, dt=1.25e-4, engine="python")
    run = simulate(m, h, duration=2.0, dt=1e-3, engine=engine_name)
    for k in ref.signals:
        assert _maxrel(run.signals[k], ref.signals[k][::8]) < 1e-7, k  # 9e-9 measured; 5.5e-4 before
    if engine_name == "native":
        # eight lanes of one group, the delays spread over 1..3 steps
        res = run_batch(cfg, 8, ["human.d1=0.001:0.003", "human.d2=0.001:0.003"], seed=2, duration=2.0, dt=1e-3,
                        record_every=1)
        for i in (0, 7):
            c = cfg.with_value("human.d1", float(res.parameters["human.d1"][i])).with_value(
                "human.d2", float(res.parameters["human.d2"][i]))
            fine = simulate_config(c, duration=2.0, dt=1.25e-4).summary
            assert res.columns["f_eh_final"][i] == pytest.approx(fine["signals"]["f_eh"]["final"], rel=1e-5)
            assert res.columns["y_e_peak"][i] == pytest.approx(fine["signals"]["y_e"]["peak"], rel=1e-5)


def test_known_input_columns_are_kept_by_signal_order_and_grid():
    """The half-step columns of an analytic input are computed once per (signal, order, grid):
    equal to a fresh evaluation, read-only, never shared between grids or signals; CSV data is
    never kept."""
    import numpy as np

    from strongarm.sim import engine
    from strongarm.sim.inputs import Signal

    engine._COLUMNS.clear()
    sig = Signal("smooth", {"to": 0.5, "t0": 1.0, "t1": 3.0, "start": 0.0})
    for steps, dt in ((100, 0.01), (200, 0.005), (100, 0.02)):
        th = np.arange(2 * steps + 1) * (0.5 * dt)
        for k in (0, 1, 2):
            a = engine._column(sig, th, k, steps, dt)
            assert np.array_equal(a, sig(th, k)) and not a.flags.writeable
            assert engine._column(sig, th, k, steps, dt) is a  # the kept array
    assert len(engine._COLUMNS) == 9
    other = Signal("smooth", {"to": 0.6, "t0": 1.0, "t1": 3.0, "start": 0.0})
    th = np.arange(801) * 0.005  # to 4 s: the two differ after t0 = 1 s
    assert not np.array_equal(engine._column(other, th, 0, 400, 0.01), engine._column(sig, th, 0, 400, 0.01))
    csv = Signal("csv", {"file": "x.csv", "column": "u", "time": "t"}, (np.array([0.0, 1.0]), np.array([0.0, 2.0])))
    n = len(engine._COLUMNS)
    assert np.array_equal(engine._column(csv, th, 0, 100, 0.01), np.interp(th, [0.0, 1.0], [0.0, 2.0]))
    assert len(engine._COLUMNS) == n
    for i in range(engine._COLUMNS_MAX + 5):  # bounded
        engine._column(sig, th, 0, 100 + i, 0.01)
    assert len(engine._COLUMNS) == engine._COLUMNS_MAX


@pytest.mark.parametrize("name, sets", [("gadi2013", [("controller.KA", 140.0)]), ("kazerooni_part2", []),
                                        ("gadi2013", [("human.d1", 0.02), ("human.d2", 0.05)])])
def test_a_known_stability_result_gives_the_run_the_reference_it_computes(name, sets, monkeypatch):
    """``simulate_config(stability=...)`` (the designer's server passes the verdicts' result) gives the
    summary the run computes itself, and computes no stability of its own."""
    from strongarm.config import load_config
    from strongarm.sim import run as R

    cfg = load_config(name, sets)
    alone = R.simulate_config(cfg).summary
    known = exact.stability(build_system(cfg))
    calls = []
    real = exact.stability
    monkeypatch.setattr(exact, "stability", lambda s, *a, **k: calls.append(1) or real(s, *a, **k))
    given = R.simulate_config(cfg, stability=known).summary
    assert given == alone
    assert calls == []
    # it is what the reference comes from: another loop's result shows in the cross-check
    other = real(build_system(load_config("gadi2013", [("controller.KA", 60.0)])))
    assert R.simulate_config(cfg, stability=other).summary["rightmost_root"] != alone["rightmost_root"]


@pytest.mark.parametrize("engine_name", ["python", "native"])
def test_a_delay_longer_than_the_run_reads_the_history_and_never_overflows(engine_name):
    """A reflex delay longer than the run: every tap lies before t = 0, so the delayed signal is its
    first sample throughout, as with a delay just past the run's end.  A delay of 3e8 s once made
    the delay buffer's size and offsets overflow (the C kernel wrote out of bounds and aborted)."""
    h = parse_spec("smooth:to=0.5,t0=0.2,t1=1")
    runs = {}
    for d1 in (2.5, 3e8, 1e11):
        cfg = load_example("gadi2013", sets=[f"human.d1={d1}", "human.d2=0.01"])
        runs[d1] = simulate(build_sim_model(build_system(cfg)), h, duration=2.0, dt=1e-3, engine=engine_name)
    for d1 in (3e8, 1e11):
        for k in runs[2.5].signals:
            assert _maxrel(runs[d1].signals[k], runs[2.5].signals[k]) < 1e-12, (d1, k)
    moved = runs[2.5].signals["f_eh"]
    assert np.ptp(moved) > 0  # the input reached the run: the comparison is not of two constants


def test_pulses_are_their_sum_and_cost_nothing_per_pulse():
    """A pulse train is the sum of its smoothed pulses (summed here one by one, off the pulse edges,
    where a sum of rounded edge times can double a value); evaluating it touches only the pulse
    each time falls in, so a count of 1e8 is the same signal as a count of 60 over 50 s."""
    from strongarm.sim.inputs import _smooth_step

    for spec in ["pulses:amp=10,t0=0.5,width=2,period=4,count=3,rise=0.2", "pulses:amp=1,t0=0,width=0.1,period=1,count=50",
                 "pulses:amp=3,t0=1,width=5,period=1,count=1,rise=0.5",
                 "pulses:amp=1,t0=0,width=0.3,period=0.5,count=7,rise=0.2"]:
        sig = parse_spec(spec)
        p = sig.params
        t = np.linspace(-1.0, 60.0, 20011)
        for k in range(sig.max_derivative() + 1):
            ref = sum(_smooth_step(t, p["t0"] + i * p["period"], p["rise"], k)
                      - _smooth_step(t, p["t0"] + i * p["period"] + p["width"], p["rise"], k) for i in range(p["count"]))
            assert np.array_equal(sig(t, k), p["amp"] * ref), (spec, k)
    t = np.linspace(0.0, 50.0, 5001)
    many = parse_spec("pulses:amp=1,t0=0.05,width=0.1,period=1,count=100000000,rise=0.02")
    few = parse_spec("pulses:amp=1,t0=0.05,width=0.1,period=1,count=60,rise=0.02")
    assert np.array_equal(many(t), few(t)) and np.array_equal(many(t, 1), few(t, 1)) and np.ptp(many(t)) == 1.0
