"""Issue 12, simulation: the equilibrium start (item 2), verdicts of short runs (item 5), and the
batch message for a delay spread below the step (item 14)."""

import math
import subprocess
import sys

import numpy as np
import pytest

from strongarm import ConfigError, ModelError
from strongarm.config import load_config, load_example
from strongarm.sim import engine
from strongarm.sim.equilibrium import EQ_RTOL
from strongarm.sim.run import simulate_config, write_csv
from strongarm.sim.summary import K_TC, Reference, summarize

from elbow import elbow_toml

# the item-1 config: a velocity-controlled DC motor, a servo-reflex arm with 30 ms
# delays, and a 2 kg mass lifted at 0.3 m (gravity m g l cos y, nonlinear in the simulation)
ELBOW = elbow_toml()
MGL = 2.0 * 9.81 * 0.3
STEP_LATE = "step:amp=0.1,t0=0.5,rise=0.2"  # constant until 0.5 s: the start must stay at rest


@pytest.fixture()
def elbow(tmp_path):
    p = tmp_path / "elbow.toml"
    p.write_text(ELBOW)
    return lambda sets=(): load_config(str(p), list(sets), None)


def _still(run, until=0.45):
    """Largest |v_e| and largest change of y_e before ``until`` (the inputs are constant there)."""
    t = run.result.t
    m = t < until
    y, v = run.result.signals["y_e"][m], run.result.signals["v_e"][m]
    return float(np.max(np.abs(v))), float(np.max(np.abs(y - y[0])))


def _initial_derivative(run):
    """The largest state derivative at the initial state over the largest term that enters it (the
    sim's own evaluation of the nonlinear model, not the balance solver's affine parts)."""
    pl = engine._Plant(run.model, run.input, run.load, None)
    Rk = pl.known_inputs(0.0)[None, :]
    eq = engine._equilibrium(pl, Rk[0], run.model.digital)
    Sd = eq.Sd if eq.Sd.shape[1] else None
    S, xd, _, _ = pl.evaluate(eq.x, eq.xc, Sd, Rk if Rk.size else None, eq.u)
    terms = [np.abs(pl.Ax) @ np.abs(eq.x[0])]
    if Sd is not None:
        terms.append(np.abs(pl.Bd) @ np.abs(Sd[0]))
    if Rk.size and pl.Br_k is not None:
        terms.append(np.abs(pl.Br_k) @ np.abs(Rk[0]))
    if eq.u is not None and pl.Br_u is not None:
        terms.append(np.abs(pl.Br_u) @ np.abs(eq.u[0]))
    scale = max(float(np.max(t)) for t in terms)
    return float(np.max(np.abs(xd))) / max(scale, 1e-300), S[0, pl.iy]


# ------------------------------------------------------------------ item 2: equilibrium start
@pytest.mark.parametrize("K", [5.0, 10.0, 15.0])
def test_replay_of_a_recorded_run_starts_at_rest_near_y0(elbow, tmp_path, K):
    """The recorded f_eh of a run drives the device: the replay must start where the run started
    (the gravity branch nearest y0 = 0), at rest, and stay there while the force is constant."""
    cfg = elbow([f"human.K={K}"])
    rec = simulate_config(cfg, duration=1.0, input_spec=STEP_LATE)
    f = tmp_path / "rec.csv"
    write_csv(rec, f)
    rep = simulate_config(cfg, replay=f)
    y0_rec, y0_rep = rec.result.signals["y_e"][0], rep.result.signals["y_e"][0]
    assert abs(y0_rep) < 0.5  # the old start was 32 pi + 0.02 (or further)
    assert y0_rep == pytest.approx(y0_rec, abs=1e-6)
    for run in (rec, rep):
        v, dy = _still(run)
        assert v < 1e-9 and dy < 1e-9
        # the static balance: f_en = -m g l cos(y) holds at the start
        assert run.result.signals["f_en"][0] == pytest.approx(-MGL * math.cos(run.result.signals["y_e"][0]), rel=1e-9)


@pytest.mark.parametrize("Kh", [15.0, 60.0])
def test_part2_with_a_lifted_mass_starts_on_the_branch_nearest_y0(tmp_path, Kh):
    """Part II's extender holding a 2 kg mass at 0.3 m (other K_h): the old start was thousands of
    radians away (1.7e6 rad in the replay, moving at 3 mrad/s)."""
    env = {"type": "lifted_mass", "m": 2.0, "l": 0.3, "y0": 0.0}
    cfg = load_example("kazerooni_part2").with_value("environment", env).with_value("compensator.Kh", Kh)
    rec = simulate_config(cfg, duration=1.0, input_spec="step:amp=1,t0=0.5,rise=0.2")
    f = tmp_path / "rec.csv"
    write_csv(rec, f)
    rep = simulate_config(cfg, replay=f)
    for run in (rec, rep):
        y = run.result.signals["y_e"][0]
        assert abs(y) <= math.pi / 2 + 1e-6
        v, dy = _still(run)
        assert v < 1e-9 and dy < 1e-9


def test_replay_branch_follows_the_operating_point(elbow, tmp_path):
    """With the position free (replay of a velocity-controlled device) every 2 pi k +- 0.0934 holds
    the load: the one nearest the configured y0 is taken."""
    cfg = elbow()
    rec = simulate_config(cfg, duration=1.0, input_spec=STEP_LATE)
    f = tmp_path / "rec.csv"
    write_csv(rec, f)
    y0 = 6 * math.pi + 0.05
    rep = simulate_config(cfg.with_value("environment.y0", y0), replay=f)
    y = rep.result.signals["y_e"][0]
    assert y == pytest.approx(6 * math.pi + abs(rec.result.signals["y_e"][0]), abs=1e-7)  # a 10-digit recording
    v, dy = _still(rep)
    assert v < 1e-9 and dy < 1e-9


def test_no_equilibrium_is_refused(elbow, tmp_path):
    """A recorded force the mass cannot balance statically (1.6 f_eh > m g l): refused, never a
    start that moves at once.  CLI: exit 2, one line naming simulation.initial."""
    f = tmp_path / "rec.csv"
    t = np.arange(0, 1.0001, 0.001)
    f.write_text("t,f_eh\n" + "\n".join(f"{a:.4f},5.0" for a in t))
    with pytest.raises(ModelError, match="no static equilibrium") as e:
        simulate_config(elbow(), replay=f)
    assert e.value.field == "simulation.initial"
    cfgp = tmp_path / "elbow.toml"
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "simulate", str(cfgp), "--replay", str(f)],
                       capture_output=True, text=True, cwd=tmp_path)
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "simulation.initial" in lines[0], p.stderr


@pytest.mark.parametrize("name,sets,Ts", [
    ("kazerooni_part2", [], None),
    ("kazerooni_part2", [], 2e-3),
    ("kazerooni1990", [], None),
    ("gadi2013", ["human.d1=0.1", "human.d2=0.05"], None),
    ("gadi2013", [], 1e-3),
])
def test_initial_state_is_a_balance_on_the_examples(name, sets, Ts):
    """The start is static: the state derivative at it (the sim's own evaluation) is below the
    stated tolerance of the size of its terms, and the run does not move before its input does."""
    cfg = load_example(name, sets=sets)
    run = simulate_config(cfg, duration=1.0, Ts=Ts)
    rel, _ = _initial_derivative(run)
    assert rel < EQ_RTOL
    assert abs(run.result.signals["v_e"][0]) < 1e-9


@pytest.mark.parametrize("limits", [{"command_max": 235.0, "rate_max": 400.0}, {"command_max": 50.0}])
def test_start_with_command_limits_is_at_rest(limits):
    """Gadi with command limits (the input starts at 1 s): the old start held the command at 0.4
    (one rate-limited step from 0) and the device moved at 1.9 m/s at once.  A balance that needs
    more than the limit starts at the limit (the weight then moves the device only if it must)."""
    cfg = load_example("gadi2013").with_value("simulation.limits", limits)
    run = simulate_config(cfg, duration=1.5)
    u = run.result.signals["F_A"]
    assert u[0] <= limits["command_max"] + 1e-12
    if u[0] < limits["command_max"]:
        v, dy = _still(run, until=0.95)
        assert v < 1e-9 and dy < 1e-9
    else:
        assert any("beyond its limit" in n for n in run.summary["notes"])


# ------------------------------------------------------------------ item 5: verdicts of short runs
def test_p4_short_run_is_undecided_and_the_verdict_follows_the_root():
    """Gadi's p4 (rightmost root +0.0893 /s): a 20 s run used to say bounded (growth -0.022)."""
    cfg = load_example("gadi2013", sets=["human.d1=0.6", "human.d2=0.15"])
    s = simulate_config(cfg, duration=20.0).summary
    assert s["bounded"] is None
    assert "too short" in s["bounded_reason"]
    assert s["rightmost_root"]["re"] == pytest.approx(0.0893, abs=2e-4)
    assert s["rightmost_root"]["stable"] is False
    assert s["cross_check"]["long_enough"] is False
    assert s["verdict"] is False and "rightmost root" in s["verdict_from"]


def test_growth_far_from_the_root_is_flagged_and_not_a_verdict():
    """Part II at K_h = 130 (root +0.138 /s) over 10 s: the estimate (0.086) is 38 % off."""
    cfg = load_example("kazerooni_part2").with_value("compensator.Kh", 130.0)
    s = simulate_config(cfg, duration=10.0).summary
    assert s["bounded"] is None
    assert s["cross_check"]["growth_agrees"] is False
    assert any("from Re s" in n for n in s["notes"])
    assert s["verdict"] is False


def test_long_enough_run_agrees_with_the_root():
    cfg = load_example("kazerooni_part2").with_value("compensator.Kh", 115.0)  # root -0.122 /s
    s = simulate_config(cfg, duration=40.0).summary
    cc = s["cross_check"]
    assert cc["time_constants_in_window"] >= K_TC and cc["growth_agrees"] is True
    assert s["bounded"] is True and cc["agree"] is True and s["verdict"] is True


def test_digital_run_is_checked_against_the_sampled_loop():
    cfg = load_example("kazerooni_part2").with_value("compensator.Kh", 115.0)
    s = simulate_config(cfg, duration=20.0, Ts=0.01).summary  # sampled root +0.55 /s
    assert "sampled" in s["rightmost_root"]["method"]
    assert s["bounded"] is False and s["cross_check"]["agree"] is True and s["verdict"] is False


def test_a_disagreement_is_flagged_and_not_bounded_is_taken():
    """The summary's logic on a run that decays clearly, against a root that says unstable."""
    run = simulate_config(load_example("kazerooni_part2"), duration=10.0)
    s = summarize(run.result, reference=Reference(complex(-1.92, 24.2), True, "test"))
    assert s["bounded"] is True and s["verdict"] is True
    s = summarize(run.result, reference=Reference(complex(0.5, 24.2), False, "test"))
    assert s["cross_check"]["agree"] is False and s["verdict"] is False
    assert any(n.startswith("DISAGREEMENT") for n in s["notes"])


def test_a_run_that_never_moves_shows_nothing_about_stability():
    """Part II at K_h = 200 (unstable) with no input stays at its balance: it was called bounded."""
    cfg = load_example("kazerooni_part2").with_value("compensator.Kh", 200.0)
    s = simulate_config(cfg, duration=5.0, input_spec="constant:value=0").summary
    assert s["bounded"] is None and "nothing moves" in s["bounded_reason"]
    assert s["verdict"] is False


def test_nonlinear_and_replay_runs_say_they_are_not_cross_checked(elbow):
    s = simulate_config(elbow(), duration=1.0, input_spec=STEP_LATE).summary
    assert s["rightmost_root"] is None and s["cross_check"] is None
    assert any("not cross-checked" in n and "gravity" in n for n in s["notes"])


def test_cli_reports_root_and_verdict_in_json_and_text():
    args = [sys.executable, "-m", "strongarm.cli", "simulate", "kazerooni_part2", "--set", "compensator.Kh=130",
            "--duration", "10"]
    import json

    p = subprocess.run(args + ["--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    d = json.loads(p.stdout)
    assert d["bounded"] is None and d["bounded_reason"] and d["verdict"] is False
    assert d["rightmost_root"]["re"] == pytest.approx(0.1379, abs=1e-3)
    p = subprocess.run(args, capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert "not decided by this run" in p.stdout and "too short" in p.stdout
    assert "rightmost +0.1378" in p.stdout and "UNSTABLE" in p.stdout
    assert "NOT bounded, from the rightmost root" in p.stdout


def test_batch_samples_at_p4_are_not_called_bounded():
    """Batches are judged by the runs' own evidence: a 20 s window is 0.4 time constants of the
    estimated rate at p4, too short to call the sample bounded (it was 1.0)."""
    from strongarm.sim.batch import run_batch

    cfg = load_example("gadi2013", sets=["human.d2=0.15"])
    res = run_batch(cfg, 2, ["human.d1=0.595:0.605"], duration=20.0)
    assert not np.any(res.columns["bounded"] == 1.0)


# ------------------------------------------------------------------ item 14: spread of a delay below dt
@pytest.mark.parametrize("spread", ["human.d1=0:0.06", "human.d1=0.0002:0.06"])
def test_delay_spread_below_dt_is_refused_up_front_naming_the_spread(spread):
    from strongarm.sim.batch import run_batch

    with pytest.raises(ConfigError, match="shorter than the integration step dt = 0.001 s") as e:
        run_batch(load_example("gadi2013"), 20, [spread])
    assert e.value.field == "--spread human.d1"
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "simulate", "gadi2013", "--samples", "20",
                        "--spread", spread], capture_output=True, text=True)
    lines = [x for x in p.stderr.splitlines() if x.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "--spread human.d1" in lines[0] and "--dt:" not in lines[0]


def _nearest_root_dense(h, target, half_width=60.0, n=600_001):
    """Independent: sign changes of h on a dense grid around the target, refined by brentq."""
    from scipy.optimize import brentq

    y = np.linspace(target - half_width, target + half_width, n)
    v = h(y)
    idx = np.flatnonzero(np.sign(v[1:]) * np.sign(v[:-1]) < 0)
    roots = [brentq(lambda a: float(h(a)), y[i], y[i + 1], xtol=1e-15) for i in idx]
    return min(roots, key=lambda r: abs(r - target)) if roots else None


@pytest.mark.parametrize("alpha,beta,target", [
    (2.0, 0.0, 0.0), (-5.0, 0.0, 6 * math.pi + 0.05), (1.0, 0.3, 3.0), (-2.0, -1.7, -7.0),
    (0.5, 0.05, 20.0), (3.0, 9.0, 0.0), (-4.0, 0.01, -40.0),
])
def test_gravity_balance_roots_against_a_dense_scan(alpha, beta, target):
    """alpha + beta y = -m g l cos y: the nearest solution to the operating point, against a dense
    scan refined by Brent (a different search: no monotone pieces)."""
    from strongarm.sim.equilibrium import _solve_on_line

    nl = {"kind": "gravity", "mgl": MGL}
    y = _solve_on_line(nl, alpha, beta, target)
    ref = _nearest_root_dense(lambda a: alpha + beta * a + MGL * np.cos(a), target)
    assert y == pytest.approx(ref, abs=1e-9)


def test_gravity_balance_without_solution_and_contact_pieces():
    from strongarm.sim.equilibrium import _solve_on_line

    assert _solve_on_line({"kind": "gravity", "mgl": MGL}, 1.01 * MGL, 0.0, 0.0) is None
    c = {"kind": "contact", "K": 2000.0, "C": 10.0, "y_c": 0.01}
    # free side: alpha + beta y = 0 at y = 0.005 (< y_c); pressed: alpha + beta y = -K (y - y_c)
    assert _solve_on_line(c, -0.5, 100.0, 0.0) == pytest.approx(0.005)
    y = _solve_on_line(c, -5.0, 100.0, 0.0)  # -alpha/beta = 0.05 > y_c: only the pressed piece
    assert y > 0.01 and -5.0 + 100.0 * y == pytest.approx(-2000.0 * (y - 0.01))


def test_sampled_run_with_delays_is_cross_checked_with_the_lifted_loop():
    """Gadi at (d1, d2) = (0.05, 0.04) s is stable in continuous time (root -0.87) but not sampled at
    1 kHz: the run's growth and the lifted sampled loop's root agree (the run was not cross-checked
    before the sampled-loop analysis took delays)."""
    from strongarm.config import load_example
    from strongarm.sim.run import simulate_config

    cfg = load_example("gadi2013", sets=["human.d1=0.05", "human.d2=0.04"])
    s = simulate_config(cfg, duration=20.0, Ts=1e-3).summary
    assert s["rightmost_root"] is not None and "lifted sampled loop" in s["rightmost_root"]["method"]
    assert s["rightmost_root"]["re"] == pytest.approx(0.30, abs=0.02) and not s["rightmost_root"]["stable"]
    assert s["verdict"] is False
    assert s["growth_rate_per_s"] == pytest.approx(s["rightmost_root"]["re"], rel=0.1)
