"""Issue 12, item 15: figures and report text.

* the bound plot drew every variant as the same black dashed line and labelled the base case by its
  environment type;
* the simulation figure had no units and left out the input and the command;
* the amplification panel climbs to 1e4..1e5 at high frequency without saying why;
* the report printed ``E_n = 0.18 s^2 -0``, repeated notes, and worded a run it cannot decide as
  "undetermined" with a growth rate of "-".
"""

import re

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from strongarm import _poly  # noqa: E402
from strongarm.cli import main  # noqa: E402
from strongarm.config import load_example  # noqa: E402
from strongarm.models.environment import lifted_mass  # noqa: E402
from strongarm.report import figures  # noqa: E402
from strongarm.report.text import bounded_text, fmt_num, format_summary, growth_text, unique_notes  # noqa: E402

@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


# ------------------------------------------------------------------ polynomials and numbers
@pytest.mark.parametrize("coeffs, text", [
    ([0.18, 0.0, -0.0], "0.18 s^2"),
    ([1.0, -2.0, 3.0], "1 s^2 - 2 s + 3"),
    ([-1.0, 0.0, -0.5], "-1 s^2 - 0.5"),
    ([0.0, 0.0, 5.0], "5"),
    ([-0.0], "0"),
    ([2.5e-7, -1e11, 0.0], "2.5e-07 s^2 - 1e+11 s"),
])
def test_polynomial_text_has_no_negative_zero_and_one_sign_per_term(coeffs, text):
    assert _poly.to_str(coeffs, fmt="g") == text


def test_lifted_mass_note_prints_its_polynomial_properly():
    # the case: 2 kg at 0.3 m, linearised at y0 = 0: the constant term is -m g l sin(0) = -0.0
    env = lifted_mass(2.0, 0.3, 9.81, 0.0)
    (note,) = env.notes
    assert "E_n = 0.18 s^2;" in note
    assert "-0" not in note and "+ -" not in note
    env = lifted_mass(2.0, 0.3, 9.81, 0.5)
    assert "E_n = 0.18 s^2 - 2.82" in env.notes[0]


def test_fmt_num_never_prints_negative_zero():
    assert fmt_num(-0.0) == "0" and fmt_num(-1e-9, 3) == "-1e-09" and fmt_num(-0.00001, 1) == "-1e-05"
    assert fmt_num(-0.4, 0) == fmt_num(-0.4, 1) == "-0.4"


LIFT = """
title = "1-DOF elbow with a lifted mass"
model = "extender"
units = "lbf, in, rad, s"
[extender]
type = "position_pd"
[extender.actuator]
form = "fitted"
Kq_over_Dm = 355.0
omega_e = 39.5
zeta_e = 0.45
Kp_over_Dm2 = 135e-7
D_m = 7.62
V_t = 13.3
beta_e = 100000.0
l_eh = 12.0
l_en = 36.0
[extender.loop]
K_t = 0.169
K_b = 0.00465
K_da = 0.0048828125
K_ad = 1638.4
K_IO = 1592.0
K_o = 1592.0
K1 = 0.94
K2 = 0.00977
[human]
type = "impedance"
S_h = { num = [0.143, 1.0, 0.0] }
[environment]
type = "lifted_mass"
m = 2.0
l = 0.3
g = 9.81
y0 = 0.0
[compensator]
type = "force_shaping"
alpha = 0.5
[analysis]
gain = "compensator.alpha"
"""


def test_analyze_report_of_a_lifted_mass(tmp_path, capsys):
    path = tmp_path / "lift.toml"
    path.write_text(LIFT)
    assert main(["analyze", str(path)]) == 0
    out = capsys.readouterr().out
    assert "E_n = 0.18 s^2;" in out
    assert "-0;" not in out and "s^2 -0" not in out and "+ -" not in out
    notes = [ln for ln in out.splitlines() if ln.startswith("  - ")]
    assert len(notes) == len(set(notes))


# ------------------------------------------------------------------------------- notes
def test_notes_are_deduplicated_in_order_and_a_parameter_prefix_is_a_repeat():
    notes = ["with delays, the w -> inf side is taken at the grid's end", "H1: 1 pole at -358 rad/s",
             "H2: 1 pole at -358 rad/s", "controller.KA: with delays, the w -> inf side is taken at the grid's end",
             "H1: 1 pole at -358 rad/s", "controller.KA: the lower end is the parameter's domain limit"]
    assert unique_notes(notes, ("controller.KA",)) == [notes[0], notes[1], notes[2], notes[5]]
    assert unique_notes(notes) == [notes[0], notes[1], notes[2], notes[3], notes[5]]


def test_gadi_report_does_not_repeat_a_note(capsys):
    # analyze gadi2013 printed "with delays, the w -> inf side ..." twice (once under controller.KA:):
    # no note may appear twice, bare or behind the analysed parameter's prefix
    import json

    assert main(["analyze", "gadi2013", "--json"]) == 0
    notes = json.loads(capsys.readouterr().out)["notes"]
    bare = [n.removeprefix("controller.KA: ") for n in notes]
    assert len(bare) == len(set(bare)) and len(notes) > 3
    assert main(["analyze", "gadi2013"]) == 0
    out = capsys.readouterr().out
    for n in bare:
        assert out.count(n[:60]) <= 1 or len(n) < 20, n


# ------------------------------------------------------------------------ simulation verdict
def _summ(bounded, growth, w=None):
    return {"input": {"signal": "u_h", "spec": "step"}, "duration_s": 3.0, "dt_s": 1e-3, "method": "rk4",
            "bounded": bounded, "growth_rate_per_s": growth, "oscillation_frequency_rad_s": w, "signals": {},
            "notes": ["why", "why"]}


def test_simulation_verdict_wording():
    assert bounded_text(_summ(True, -0.5)) == "yes" and bounded_text(_summ(False, 0.3)) == "NO"
    text = bounded_text(_summ(None, -0.62))
    assert "undetermined" not in text and "not decided by this run" in text and "decays at -0.62 1/s" in text
    assert "grows at 0.1 1/s" in bounded_text(_summ(None, 0.1))
    assert growth_text(_summ(None, None)) == "not estimated by this run (see the notes)"
    assert growth_text(_summ(True, -0.5, 3.0)) == "-0.5 1/s (decaying, oscillating at 3 rad/s)"
    out = format_summary(_summ(None, -0.62))
    assert "undetermined" not in out and " - 1/s" not in out
    assert out.count("  - why") == 1


# ------------------------------------------------------------------------------- figures
def test_bound_plot_gives_each_case_its_own_style_and_label():
    cfg = load_example("kazerooni_part2")
    fig, (ax,) = figures.new_figure()
    figures.draw_bound(ax, cfg)
    bounds = [ln for ln in ax.get_lines() if ln.get_label().startswith("bound")]
    labels = [ln.get_label() for ln in bounds]
    assert len(bounds) == 1 + len(cfg.variants())
    assert labels[0].startswith("bound, base config")
    assert all(f"variant {v}" in lab for v, lab in zip(cfg.variants(), labels[1:]))
    styles = {(matplotlib.colors.to_hex(ln.get_color()), str(ln.get_linestyle())) for ln in bounds}
    assert len(styles) == len(bounds)


def test_bound_plot_styles_stay_distinct_for_many_variants():
    assert len(set(figures._VARIANT_STYLES)) == len(figures._VARIANT_STYLES) >= 6
    assert ("k", "-") not in figures._VARIANT_STYLES and all(c != "C0" for c, _ in figures._VARIANT_STYLES)


@pytest.mark.parametrize("name, units", [
    ("gadi2013", {"y_e": "m", "v_e": "m/s", "f_eh": "N", "F_A": "N", "theta_vd": "rad"}),
    ("kazerooni1990", {"y_e": "rad", "v_e": "rad/s", "f_eh": "lbf", "u_e": "rad", "u_h": "lbf"}),
    ("kazerooni_part2", {"y_e": "rad", "f_en": "lbf", "u_e": "number"}),
])
def test_signal_units_come_from_the_config(name, units):
    got = figures.signal_units(load_example(name))
    assert {k: got[k] for k in units} == units


def test_run_figure_shows_the_input_and_the_command_with_units():
    from strongarm.sim.run import simulate_config

    cfg = load_example("kazerooni1990")
    run = simulate_config(cfg, duration=1.0)
    fig, axes = plt.subplots(5, 1)
    figures.draw_run(axes, run, "t", figures.signal_units(cfg))
    labels = [a.get_ylabel() for a in axes]
    assert labels == ["u_h, input (lbf)", "f_eh, person (lbf)", "f_en, environment (lbf)", "y_e, position (rad)",
                      "u_e, command (rad)"]
    t = np.asarray(run.result.t)
    (line_in,) = [ln for ln in axes[0].get_lines() if ln.get_label() == "u_h (input)"]
    assert np.allclose(line_in.get_ydata(), run.input(t))
    (line_u,) = axes[4].get_lines()
    assert np.array_equal(line_u.get_ydata(), run.result.signals["u_e"])


def test_a_config_without_units_says_so_on_the_axes():
    from types import SimpleNamespace

    cfg = SimpleNamespace(model=SimpleNamespace(units="", model="extender", extender=SimpleNamespace(type="transfer")))
    units = figures.signal_units(cfg)
    assert units["f_eh"] == units["y_e"] == units["u_e"] == ""
    assert figures._unit(units, "y_e") == " (unit not stated in the config)"


def test_amplification_panel_explains_the_high_frequency_rise():
    cfg = load_example("gadi2013")
    fig, axes = figures.new_figure(ncols=2)
    figures.draw_amplification(axes, cfg)
    ax = axes[1]
    labels = [ln.get_label() for ln in ax.get_lines()]
    assert labels == ["|f_en / f_eh|", "|f_eh / f_ext|", "|f_en / f_ext|"]
    ratio, eh, en = (np.asarray(ln.get_ydata()) for ln in ax.get_lines())
    assert np.allclose(ratio, en / eh, rtol=1e-9)  # the ratio is the quotient of the two drawn maps
    texts = " ".join(t.get_text() for t in ax.texts).replace("\n", " ")
    assert "f_eh -> 0 faster than f_en" in texts
    m = re.search(r"\|f_eh/f_ext\| falls as w\^(-[\d.]+)", texts)
    assert m and float(m.group(1)) < -1.5  # Gadi: f_eh/f_ext ~ w^-2, f_en/f_ext ~ 1


def test_high_frequency_note_only_when_the_ratio_climbs():
    w = np.logspace(-2, 3, 300)
    flat = np.full_like(w, 20.0)
    assert figures.high_frequency_note(w, flat, np.ones_like(w), flat, "u_h", 20.0) == ""
    falling = 20.0 / (1 + (w / 10) ** 2)
    assert figures.high_frequency_note(w, falling, np.ones_like(w), falling, "u_h", 20.0) == ""
    eh = 1.0 / (1 + (w / 10) ** 2)
    note = figures.high_frequency_note(w, 1.0 / eh, eh, np.ones_like(w), "f_ext", 1.0)
    assert "rises as w^2" in note and "falls as w^-2" in note and "is flat" in note
