"""Bad input found in review: each is refused with exit 2 and one line naming the field.

Also the behaviours that came with the fixes: replay lengths, CSV parsing, open parameter
domains, figure titles, and the simulate JSON's keys.
"""

import json
from pathlib import Path

import numpy as np
import pytest

from strongarm.cli import main
from strongarm.config import load_config, load_example
from strongarm.analysis.delay_study import MAX_SWEEP_POINTS
from strongarm.design import cli as design_cli
from strongarm.errors import ConfigError, InputError, StrongarmError
from strongarm.sim.engine import MAX_STEPS

EX = Path(__file__).resolve().parents[1] / "examples"
GADI = str(EX / "gadi2013.toml")
P2 = str(EX / "kazerooni_part2.toml")


def cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.parametrize(
    "args, field, text",
    [
        (("analyze", P2, "--gain", "title"), "title", "not a scalar number"),
        (("analyze", P2, "--gain", "human"), "human", "not a scalar number"),
        (("plot", P2, "--what", "rootlocus", "--gain", "title", "-o", "{tmp}/r.png"), "title", "not a scalar"),
        (("simulate", GADI, "--duration", "1e7"), "--duration", f"more than the {MAX_STEPS:.3g}"),
        (("simulate", GADI, "--samples", "3", "--spread", "device.M=5%", "--seed", "-1"), "--seed", "non-negative"),
        (("simulate", GADI, "--samples", "3", "--spread", "device.M=5%", "--spread", "device.M=9%"),
         "--spread device.M", "more than once"),
        (("simulate", GADI, "--samples", "3", "--spread", "device.M=-1:30"), "--spread device.M",
         "leaves the parameter's domain (0, inf)"),
        (("simulate", GADI, "--input", "smooth:to=1,to=2,t0=0,t1=1"), "--input", "'to' is given more than once"),
        (("delays", GADI, "--sweep", "human.d1=0:0.1:5", "-o", "{tmp}/s.csv"), "human.d1", "is a delay"),
        (("delays", GADI, "--sweep", "device.M=-1:10:5", "-o", "{tmp}/s.csv"), "device.M", "domain (0, inf)"),
        (("export-c", GADI, "--rt", "k_a=3", "-o", "{tmp}/x"), "--rt k_a", "designed control law"),
        (("export-c", GADI, "--rt", "dt_s=0.002", "-o", "{tmp}/x"), "--rt dt_s", "use --rate"),
        (("export-c", GADI, "--rt", "u_max=5", "--rt", "u_max=6", "-o", "{tmp}/x"), "--rt u_max", "more than once"),
        (("export-c", GADI, "--rt", "u_max", "-o", "{tmp}/x"), "--rt", "expected KEY=VALUE"),
        (("export-c", GADI, "--rt", "engage_force=0.01", "-o", "{tmp}/x"), "--rt engage_force", "release_force"),
        (("delays", GADI, "--set", "human.E=1e300"), "human.E", "overflows floating point"),
        # second review
        (("simulate", GADI, "--png", "{tmp}/fig.txt"), "--png", "must end in .png, .pdf or .svg"),
        (("simulate", GADI, "-o", "{tmp}/s.png", "--png", "{tmp}/s.png"), "--png", "one would overwrite the other"),
        (("delays", GADI, "--png", "{tmp}/only.png"), "--png", "give one of them"),
        (("delays", GADI, "-o", "{tmp}/only.csv"), "-o", "give one of them"),
        (("delays", GADI, "--points", "30"), "--points", "has no effect here"),
        (("delays", GADI, "--maps"), "--maps", "needs --sweep"),
        (("delays", GADI, "--map", "-o", "{tmp}/m.csv", "--points", "100000000"), "--points", "between 2 and"),
        (("delays", GADI, "--map", "-o", "{tmp}/m.csv", "--d1-max", "1e6"), "--d1-max", "crossing-curve branches"),
        (("delays", GADI, "--map", "-o", "{tmp}/m.csv", "--d1-max", "-1"), "--d1-max", "positive"),
        (("delays", GADI, "--horizon", "-1"), "--horizon", "positive"),
        (("simulate", GADI, "--method", "adaptive", "--set", "human.d1=0.1"), "--method", "delay-free"),
        (("simulate", GADI, "--samples", "2", "--spread", "device.M=5%", "--method", "adaptive"), "--method",
         "not a batch"),
        (("simulate", GADI, "--samples", "2", "--spread", "device.M=5%", "--png", "{tmp}/b.png"), "--png",
         "not a batch"),
        (("export-c", GADI, "--rt", "u_min=300", "-o", "{tmp}/x"), "u_max", "(with --rt u_min=300)"),
        (("analyze", GADI, "--set", "controller.KA=3", "--set", "controller.KA=4"), "--set controller.KA",
         "more than once"),
        (("plot", GADI, "--what", "rootlocus", "--gain", "human.d1", "-o", "{tmp}/r.png"), "human.d1", "is a delay"),
        (("plot", P2, "--what", "amplification", "-o", "{tmp}/a.png"), "--what", "free space"),
        # a missing recording names the option that gave it, not an internal "csv"
        (("simulate", GADI, "--replay", "{tmp}/missing.csv"), "--replay", "CSV file not found"),
        (("simulate", GADI, "--input", "csv:file={tmp}/missing.csv,column=f_eh"), "--input", "CSV file not found"),
        # found by a fuzzer of extreme values: runs too stiff to take (they allocated TiB), a model
        # that is not finite, verdicts that contradict each other at absurd values (exit 1), a reflex
        # delay named as the analyses name it
        (("simulate", GADI, "--set", "human.J=1e-9"), "human.J", "stiff model: its fastest mode"),
        (("simulate", GADI, "--set", "human.B=1e300"), "human.B", f"more than the {MAX_STEPS:.3g} one run may take"),
        (("simulate", str(EX / "kazerooni1990.toml"), "--set", "extender.loop.K_ad=1e9"), "extender.loop.K_ad",
         "stiff model"),
        (("simulate", str(EX / "kazerooni1990.toml"), "--set", "environment.C=1e-300"), "environment.C",
         "not finite"),
        (("analyze", P2, "--set", "compensator.tau=1e9"), "compensator.tau", "contradictory verdicts, none is reported"),
        (("analyze", GADI, "--set", "human.d1=1e9"), "human.d1", "implausibly long for a reflex delay"),
        (("simulate", GADI, "--duration", "99999"), "--duration", f"more than the {MAX_STEPS:.3g}"),  # once out of memory
        (("analyze", GADI, "--set", "human.J=1e-9"), "delays", "crossing frequencies up to"),  # blamed horizon_s
        # a file whose folder exists but that cannot be created (exit 1 with FileNotFoundError)
        (("plot", P2, "--what", "bound", "-o", "/proc/strongarm-no-such.png"), "/proc/strongarm-no-such.png",
         "cannot be written"),
        (("design", GADI, "--tune", "controller.KA=1:200", "--samples", "1", "-o", "/proc/strongarm-no-such.toml"),
         "-o", "/proc/strongarm-no-such.toml cannot be written"),
        # a sample time so long that the discretisation overflows: no field, "numerical failure"
        (("design", GADI, "--tune", "controller.KA=1:200", "--samples", "1", "--rate", "1e-300"), "--rate",
         "too long for the loop's dynamics"),
        (("analyze", GADI, "--rate", "1e-300"), "--rate", "its discretisation overflows"),
        # a delay far too short for the spectral method named as itself (it blamed radius, max_size)
        (("analyze", GADI, "--set", "human.d2=1e-300"), "human.d2", "too short against the model's time scale"),
        (("analyze", GADI, "--set", "human.d2=1e-16"), "human.d2", "give 0 for no delay"),
        # design: bounds on what one run may ask for (these ran for minutes or exited 1)
        (("design", GADI, "--tune", "controller.KA=1:200", "--delay-box", "10,10"), "--delay-box",
         f"more than {design_cli.MAP_POINTS:.3g}"),
        (("design", GADI, "--tune", "controller.KA=1:200", "--seed", "4294967296"), "--seed", "2^32 - 1"),
        (("design", GADI, "--tune", "controller.KA=1:200", "--samples", "10000000"), "--samples",
         f"from 1 to {design_cli.MAX_SAMPLES}"),
        (("design", GADI, "--tune", "controller.KA=1:200", "--delay-margin", "0.05", "--pareto", "100000"), "--pareto",
         f"at most {design_cli.MAX_FRONT}"),
        (("simulate", GADI, "--method", "adaptive", "--set", "human.J=1e-9"), "--method", "use --method rk4"),  # hung
        (("simulate", GADI, "--method", "adaptive", "--duration", "2000"), "--duration", "the adaptive integrator"),
        (("simulate", GADI, "--Ts", "4294967.296"), "--Ts", "longer than the run"),  # 2^32 steps: SIGFPE once
        (("simulate", GADI, "--set", "simulation.Ts=1e300"), "simulation.Ts", "longer than the run"),
        (("simulate", P2, "--Ts", "1e300"), "--Ts", "longer than the run"),  # blamed beta_e (its discretisation)
        # argparse's own refusals: the same form as every error, naming the option
        (("delays", GADI, "--map", "--points", "1.5", "-o", "{tmp}/m.csv"), "--points", "invalid int value: '1.5'"),
        (("plot", P2, "--what", "bode", "-o", "{tmp}/p.png"), "--what", "see strongarm plot --help"),
        (("analyze", P2, "--frob"), None, "unrecognized arguments: --frob"),
        (("delays", GADI, "--sweep", "controller.KA=50:200:1000000000", "-o", "{tmp}/s.csv"), "--sweep",
         f"more than the {MAX_SWEEP_POINTS} one sweep may take"),
    ],
)
def test_refused_with_status_2_and_one_line(capsys, tmp_path, args, field, text):
    args = [a.replace("{tmp}", str(tmp_path)) for a in args]
    code, out, err = cli(capsys, *args)
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert text in lines[0]
    assert lines[0].startswith("strongarm: error: ")
    if field is not None:
        assert lines[0].startswith(f"strongarm: error: {field}: ")
    assert not list(tmp_path.iterdir())  # nothing written


def test_extreme_parameters_print_no_warnings_and_stay_correct(capsys):
    code, out, err = cli(capsys, "analyze", P2, "--set", "compensator.Kh=1e200", "--json", "--no-variants")
    assert code == 0 and err == "", err
    assert json.loads(out)["stable"] is False


# --------------------------------------------------------------- replay
def _write(path, text):
    path.write_text(text)
    return str(path)


def test_replay_runs_for_the_recording_and_refuses_more(capsys, tmp_path):
    t = np.arange(0, 2.0001, 0.001)
    rec = _write(tmp_path / "rec.csv", "t,f_eh\n" + "".join(f"{a:.6f},{5 * np.sin(2 * a):.6f}\n" for a in t))
    code, out, err = cli(capsys, "simulate", GADI, "--replay", rec, "--json")
    assert code == 0, err
    assert json.loads(out)["duration_s"] == pytest.approx(2.0)  # the recording, not the config's 10 s
    code, out, err = cli(capsys, "simulate", GADI, "--replay", rec, "--duration", "1.5", "--json")
    assert code == 0 and json.loads(out)["duration_s"] == pytest.approx(1.5)
    code, out, err = cli(capsys, "simulate", GADI, "--replay", rec, "--duration", "3")
    assert code == 2 and err.startswith("strongarm: error: --duration: ") and "longer than the recording" in err


def test_replay_of_a_recording_that_does_not_start_at_zero_is_refused(capsys, tmp_path):
    rec = _write(tmp_path / "late.csv", "t,f_eh\n3.0,1\n3.5,2\n4.0,1\n")
    code, out, err = cli(capsys, "simulate", GADI, "--replay", rec)
    assert code == 2 and "starts at t = 3 s" in err and "to_replay_csv" in err


def test_a_run_written_by_simulate_replays_as_it_is(capsys, tmp_path):
    out_csv = tmp_path / "run.csv"
    assert cli(capsys, "simulate", GADI, "--duration", "1", "-o", str(out_csv))[0] == 0
    code, out, err = cli(capsys, "simulate", GADI, "--replay", str(out_csv), "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["duration_s"] == pytest.approx(1.0) and d["input"]["signal"] == "f_eh_recorded"


# --------------------------------------------------------------- CSV files
@pytest.mark.parametrize(
    "content, text",
    [
        (b"t,f_eh\n0,1\n\xff\xfe,2\n", "not UTF-8"),
        (b"t,f_eh\n0,1\n1,2,3\n", ":3: 3 fields, the header has 2"),
        (b"# a comment\n# another\nt,f_eh\n0,1\n1,x\n", ":5: non-numeric"),
        (b"t,f_eh\n0,1\n# skipped\n1,2\n0.5,3\n", ":5: time does not increase"),
        (b"t,f_eh,f_eh\n0,1,1\n1,2,2\n", "repeated column name(s) ['f_eh']"),
    ],
)
def test_malformed_csv_names_the_line(tmp_path, content, text):
    from strongarm.sim.inputs import load_csv

    p = tmp_path / "bad.csv"
    p.write_bytes(content)
    with pytest.raises(InputError) as e:
        load_csv(p, "f_eh")
    assert text in str(e.value)


def test_a_bad_simulation_table_is_refused_when_the_config_loads(tmp_path):
    src = (EX / "gadi2013.toml").read_text()
    bad = src.replace('input = { kind = "smooth", to = 0.5, t0 = 1.0, t1 = 3.0 }',
                      'input = { kind = "smooth", to = 0.5, t0 = 3.0, t1 = 1.0 }')
    assert bad != src
    p = tmp_path / "bad.toml"
    p.write_text(bad)
    with pytest.raises(ConfigError, match=r"^simulation\.input\.t1: t1 must be after t0"):
        load_config(p)


# ------------------------------------------------------- parameter domains
def test_an_open_domain_end_is_reported_as_the_domain_not_a_rounding_residue(gadi):
    from strongarm.analysis.exact import stable_interval

    iv = stable_interval(gadi, "device.M")
    assert iv.range[0] == 0.0 and iv.end_kind[0] == "domain" and iv.closed[0] is False


def test_an_open_lower_limit_is_never_evaluated(part2):
    """human.I_m1 > 0: the stepped small-gain search stops short of 0 and says so."""
    from strongarm.analysis.small_gain import small_gain_interval
    from strongarm.report.text import fmt_range

    iv = small_gain_interval(part2, "human.I_m1")
    assert iv.end_kind[0] == "searched" and 0 < iv.range[0] <= 200.0 / 1e6 * 1.0001
    assert "(searched)" in fmt_range(iv, "human.I_m1")
    assert any("open (excluded)" in n for n in iv.notes)


# ------------------------------------------------------- reports and figures
def test_overrides_appear_in_the_report_and_the_json(capsys):
    code, out, err = cli(capsys, "analyze", P2, "--set", "compensator.Kh=20", "--no-variants")
    assert code == 0 and "--set compensator.Kh=20" in out.splitlines()[1]
    code, out, err = cli(capsys, "analyze", P2, "--set", "compensator.Kh=20", "--no-variants", "--json")
    assert json.loads(out)["overrides"] == ["compensator.Kh=20"]
    assert load_example("kazerooni_part2", sets=["compensator.Kh=20"]).label.endswith("[compensator.Kh=20]")


def test_simulate_json_always_has_a_load_key(capsys):
    code, out, err = cli(capsys, "simulate", P2, "--duration", "1", "--json")
    assert code == 0 and "load" in json.loads(out) and json.loads(out)["load"] is None


def _amp_axes(cfg, gain):
    from strongarm.report.figures import draw_amplification, new_figure

    fig, axes = new_figure(ncols=2)
    draw_amplification(axes, cfg, gain)
    return axes[0]


def test_amplification_figure_fits_a_line_only_to_an_affine_dependence(part2, part2_constrained, part1):
    from strongarm.analysis.exact import stable_interval

    with pytest.raises(ConfigError, match="free space"):  # f_en = 0: nothing to draw
        _amp_axes(part2, "compensator.Kh")
    ax = _amp_axes(part2_constrained, "compensator.Kh")  # Part II eq. 14: affine in Kh
    assert len(ax.lines) == 2
    ax = _amp_axes(part1, "compensator.alpha")  # force shaping: 1/alpha-like, not affine
    assert len(ax.lines) == 1
    x = ax.lines[0].get_xdata()
    lo, hi = stable_interval(part1, "compensator.alpha").range
    assert np.all(x > lo) and (hi is None or np.all(x < hi))


def test_the_run_figure_puts_each_force_on_its_own_axis(tmp_path, gadi):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from strongarm.report.figures import draw_run, signal_units
    from strongarm.sim.run import simulate_config

    run = simulate_config(gadi, duration=1.0)
    fig, axes = plt.subplots(5, 1)
    draw_run(axes, run, "t", signal_units(gadi))
    assert [a.get_ylabel() for a in axes] == ["theta_vd, input (rad)", "f_eh, person (N)", "f_en, environment (N)",
                                              "y_e, position (m)", "F_A, command (N)"]
    plt.close(fig)


def test_all_errors_are_value_errors():
    assert issubclass(StrongarmError, ValueError)


# ------------------------------------------------------------ second review
def test_dotted_set_creates_an_optional_table_and_bare_words_may_hold_dots(capsys):
    cfg = load_config(str(EX / "kazerooni1990.toml"), ["compensator.realization.n=3"])
    assert cfg.model.compensator.realization.n == 3
    with pytest.raises(ConfigError, match=r"^--set compensator\.foo\.n: unknown key"):
        load_config(str(EX / "kazerooni1990.toml"), ["compensator.foo.n=3"])
    cfg = load_config(P2, ["analysis.gain=human.I_m1"])
    assert cfg.model.analysis.gain == "human.I_m1"


def test_api_errors_name_the_argument(part2):
    from strongarm import lti
    from strongarm.analysis.small_gain import small_gain_interval
    from strongarm.sim.run import simulate_config

    with pytest.raises(ConfigError, match=r"^compensator\.type: is not a scalar number"):
        small_gain_interval(part2, "compensator.type")
    with pytest.raises(InputError, match=r"^--dt: must be a number"):
        simulate_config(part2, dt="x")
    with pytest.raises(StrongarmError, match=r"^num: .*finite"):
        lti.TF([float("nan")], [1.0])
    with pytest.raises(StrongarmError, match=r"^den: .*finite"):
        lti.TF([1.0], [1.0, float("inf")])


def test_closed_loop_cancels_the_integrator_no_force_sees(part2):
    from strongarm.config import build_system
    from strongarm.system import s_factor

    sys = build_system(part2)
    assert sys.hidden_integrators == 1
    raw, t = sys.closed_loop("f_eh", "u_h", cancel=False), sys.closed_loop("f_eh", "u_h")
    assert s_factor(raw.num) == s_factor(raw.den) == 1
    assert s_factor(t.num) == 0 and s_factor(t.den) == 0
    w = np.array([0.3, 3.0, 30.0])
    np.testing.assert_allclose(t.freqresp(w), raw.freqresp(w), rtol=1e-12)
    y = sys.closed_loop("y_e", "u_h")  # the position does see it
    assert s_factor(y.den) == 1 and s_factor(y.num) == 0


def test_analyze_reports_the_amplification_slope(capsys):
    code, out, err = cli(capsys, "analyze", P2, "--variant", "constrained", "--json")
    sl = json.loads(out)["amplification"]["slope"]
    assert sl["affine"] and sl["slope"] == pytest.approx(1.314, abs=5e-4)  # Part II Fig. 12, eq. 14
    code, out, err = cli(capsys, "analyze", str(EX / "kazerooni1990.toml"), "--json", "--no-variants")
    sl = json.loads(out)["amplification"]["slope"]
    # force shaping: |f_en/f_eh| is about 1/alpha, so the local slope is about -1/alpha^2 = -4 at 0.5
    assert not sl["affine"] and sl["local_slope"] == pytest.approx(-4.0, rel=0.1)
    code, out, err = cli(capsys, "analyze", P2, "--json", "--no-variants")
    assert json.loads(out)["amplification"]["slope"] is None  # free space: the static ratio is 0


def test_delays_report_says_why_there_is_no_critical_delay(capsys, tmp_path):
    p = tmp_path / "qp.toml"
    p.write_text('model = "quasipolynomial"\n[quasipolynomial]\ndelays = { tau = 2.5 }\n'
                 'terms = [ { coeffs = [1.0, 0.0, 1.0] }, { coeffs = [-0.5, 0.0], multiples = { tau = 1 } } ]\n')
    code, out, err = cli(capsys, "delays", str(p))
    assert code == 0 and "none: unstable without delay" in out


def test_an_unknown_initial_state_is_refused_by_every_integrator(part2):
    from strongarm.sim.engine import simulate
    from strongarm.sim.run import config_input, config_model

    model = config_model(part2, None)
    for method in ("rk4", "adaptive"):
        with pytest.raises(InputError, match=r"^initial: unknown initial state 'bogus'"):
            simulate(model, config_input(part2), duration=1.0, method=method, initial="bogus")


def test_contradictory_verdicts_are_a_defect_unless_a_parameter_is_extreme(monkeypatch):
    """No verdict is output either way; the error says whose it is: strongarm's (InternalError)
    at ordinary values, the input's (AnalysisError naming the parameter) past EXTREME_DECADES."""
    from strongarm.analysis import analyze, consistency
    from strongarm.errors import AnalysisError, InternalError

    monkeypatch.setattr(consistency, "contradictions", lambda a: ["a planted contradiction"])
    with pytest.raises(InternalError, match="a planted contradiction"):
        analyze(load_example("kazerooni_part2"), include_variants=False)
    far = 10 ** (consistency.EXTREME_DECADES + 1)
    with pytest.raises(AnalysisError, match="a planted contradiction") as e:
        analyze(load_example("kazerooni_part2", sets=[f"compensator.tau={far}"]), include_variants=False)
    assert e.value.field == "compensator.tau"


def test_the_native_kernel_is_never_passed_a_size_that_wraps_or_a_zero_divisor():
    import collections

    from strongarm.errors import InternalError
    from strongarm.native import available
    from strongarm.sim.native import run_native

    if not available():
        pytest.skip("the native kernel is not built")
    for k, v in (("ratio", 0), ("steps", 2**32), ("Lbuf", 0)):
        with pytest.raises(InternalError, match=k):
            run_native(collections.defaultdict(lambda: 1, {k: v}), 1, 1e-3)


def test_the_adaptive_integrator_stops_at_its_evaluation_budget(monkeypatch):
    from strongarm.errors import ModelError
    from strongarm.sim import engine
    from strongarm.sim.run import simulate_config

    cfg = load_example("kazerooni_part2")
    ok = simulate_config(cfg, method="adaptive", duration=1.0)
    assert ok.result.method == "adaptive"
    monkeypatch.setattr(engine, "MAX_ADAPTIVE_EVALUATIONS", 200)
    with pytest.raises(ModelError, match="evaluated the model 2e\\+02 times") as e:
        simulate_config(cfg, method="adaptive", duration=1.0)
    assert e.value.field == "--method"


def test_a_people_table_that_is_not_text_is_refused(capsys, tmp_path):
    path = tmp_path / "bin.csv"
    path.write_bytes(b"\xff\xfe\x00human.K\n\x00\x01")
    code, out, err = cli(capsys, "design", GADI, "--tune", "controller.KA=1:200", "--people", str(path))
    assert code == 2 and err.startswith(f"strongarm: error: --people: {path} is not UTF-8 text") and err.count("\n") == 1, err


@pytest.mark.parametrize("tail,needle", [
    ("\nx = " + "[" * 2000 + "]" * 2000 + "\n", "too deeply to read"),  # tomllib's recursion
    ("\n[" + ".".join(["a"] * 5000) + "]\n", "more than 32 deep"),  # parsed, then pickled and merged recursively
    ("\n[variants.v]\ncontroller = " + "{a=" * 500 + "1" + "}" * 500 + "\n", "too deeply"),
])
def test_a_config_nested_too_deeply_is_refused(capsys, tmp_path, tail, needle):
    path = tmp_path / "deep.toml"
    path.write_text(Path(GADI).read_text() + tail)
    code, out, err = cli(capsys, "analyze", str(path))
    assert code == 2 and err.startswith("strongarm: error: CONFIG: ") and needle in err and err.count("\n") == 1, err


def test_a_config_that_is_not_a_regular_file_is_refused_unread(capsys):
    import os

    if not os.path.exists("/dev/zero"):
        pytest.skip("no /dev/zero")
    code, out, err = cli(capsys, "analyze", "/dev/zero")  # read for ever, then MemoryError
    assert code == 2 and err.strip() == "strongarm: error: CONFIG: /dev/zero is not a regular file", err


def test_an_infinite_percentage_of_a_human_box_is_refused(capsys):
    code, out, err = cli(capsys, "design", GADI, "--tune", "controller.KA=1:200", "--human", "human.K=-50%:1e999%")
    assert code == 2 and err.startswith("strongarm: error: --human human.K: ") and "inf%" in err, err
