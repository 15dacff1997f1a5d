"""Issue 12 items 7, 8, 12, 13, 14: configs every command accepts or refuses cleanly, the config
reference, transfer-function coefficients as parameters, the rotary servo-reflex arm, and messages."""

import copy
import json

import numpy as np
import pytest

from strongarm.cli import build_parser, main
from strongarm.config import build_system, get_path, load_config, param_domain, split_path, validate
from strongarm.errors import ConfigError, ModelError, NotApplicableError
from strongarm.models import human as Hm

from elbow import elbow_toml


def cli(capsys, *args):
    code = main(list(args))
    out, err = capsys.readouterr()
    return code, out, err


def refused(capsys, *args):
    """The command exits 2 with one line on stderr; returns that line."""
    code, out, err = cli(capsys, *args)
    assert code == 2, (code, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    return lines[0]


def write(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


QP = """model = "quasipolynomial"
[quasipolynomial]
delays = { tau = 1.0 }
terms = [ { coeffs = [1.0, 2.0, 1.0] } ]
"""

IMPEDANCE_ARM = """model = "extender"
[extender]
type = "transfer"
G_e  = { num = [0.02], den = [0.0004, 0.016, 1.0, 0.0] }
S_eh = { num = [0.01], den = [0.0004, 0.016, 1.0, 0.0] }
S_en = { num = [0.01], den = [0.0004, 0.016, 1.0, 0.0] }
[human]
type = "impedance"
S_h = { num = [0.05, 1.5, 40.0] }
[environment]
type = "free"
[compensator]
type = "transfer"
H1 = { num = [2.0], den = [0.01, 1.0] }
[simulation]
input = { kind = "step", amp = 1.0 }
"""


# ------------------------------------------------------------- item 7
def test_delay_free_quasipolynomial_analyses(capsys, tmp_path):
    path = write(tmp_path, "qp.toml", QP)
    code, out, err = cli(capsys, "analyze", path)
    assert code == 0, err
    assert "Exact stability: STABLE" in out and "-1" in out


def test_quasipolynomial_refuses_block_commands_with_one_line(capsys, tmp_path):
    path = write(tmp_path, "qp.toml", QP)
    for args in (("simulate", path), ("export-c", path, "-o", str(tmp_path / "x")),
                 ("plot", path, "--what", "bound", "-o", str(tmp_path / "b.png")),
                 ("plot", path, "--what", "amplification", "-o", str(tmp_path / "a.png"))):
        line = refused(capsys, *args)
        assert line.startswith("strongarm: error: model: ") and "quasipolynomial" in line
    assert sorted(p.name for p in tmp_path.iterdir()) == ["qp.toml"]


def test_quasipolynomial_system_refuses_block_attributes_but_not_hasattr():
    sys_ = build_system(load_config(_example_copy(QP)))
    assert not hasattr(sys_, "extender") and not hasattr(sys_, "force_maps")
    with pytest.raises(NotApplicableError, match="no blocks"):
        sys_.force_maps
    with pytest.raises(AttributeError) as e:  # a name no system has stays an ordinary bug
        sys_.no_such_attribute
    assert not isinstance(e.value, NotApplicableError)


def _example_copy(text):
    import tempfile

    f = tempfile.NamedTemporaryFile("w", suffix=".toml", delete=False)
    f.write(text)
    f.close()
    return f.name


# ------------------------------------------------------------- item 14: messages
def test_key_typo_names_the_unknown_key_and_the_nearest(capsys, tmp_path):
    text = load_config("kazerooni_part2").source
    src = open(text).read().replace("\nKh = 15.0", "\nKhh = 15.0")
    assert "Khh = 15.0" in src
    line = refused(capsys, "analyze", write(tmp_path, "typo.toml", src))
    assert line.startswith("strongarm: error: compensator.Khh: unknown key") and "did you mean 'Kh'" in line
    line = refused(capsys, "analyze", "kazerooni_part2", "--set", "compensator.Khh=3")
    assert line.startswith("strongarm: error: --set compensator.Khh: unknown key") and "'Kh'" in line
    line = refused(capsys, "analyze", "kazerooni_part2", "--set", "compensatr.Kh=3")
    assert line.startswith("strongarm: error: --set compensatr.Kh: unknown key compensatr") and "'compensator'" in line


@pytest.mark.parametrize("table, bad, near", [
    (("extender", "loop"), "K_tt", "K_t"),
    ((), "modle", "model"),
    (("simulation",), "duraton", "duration"),
    (("controller",), "kA", "KA"),
])
def test_typos_anywhere_suggest_the_key_of_that_table(table, bad, near):
    raw = load_config("gadi2013" if table == ("controller",) else "kazerooni_part2").raw
    raw = copy.deepcopy(raw)
    node = raw
    for t in table:
        node = node[t]
    if near in node:
        node[bad] = node.pop(near)
    else:
        node[bad] = 1.0
    with pytest.raises(ConfigError) as e:
        validate(raw)
    assert e.value.field == ".".join(table + (bad,)) and f"did you mean {near!r}" in e.value.message


def test_typo_inside_a_matrix_of_transfer_functions_gives_a_clean_path():
    raw = copy.deepcopy(load_config(_example_copy(IMPEDANCE_ARM)).raw)
    raw["extender"]["G_e"] = [[{"num": [1.0], "dem": [1.0, 1.0]}]]
    with pytest.raises(ConfigError) as e:
        validate(raw)
    assert e.value.field == "extender.G_e[0][0].dem" and "'den'" in e.value.message


@pytest.mark.parametrize("key", ["compensator.Kh", "human.phi", "extender.actuator.Kq_over_Dm", "compensator.tau"])
def test_overflowing_parameter_is_named(capsys, key):
    line = refused(capsys, "analyze", "kazerooni_part2", "--no-variants", "--set", f"{key}=1e300")
    assert line.startswith(f"strongarm: error: {key}: ") and "numerical failure" not in line


def test_rt_field_names_are_checked_before_any_file(capsys, tmp_path):
    line = refused(capsys, "export-c", str(tmp_path / "missing.toml"), "-o", str(tmp_path / "x"), "--rt", "u_maxx=3")
    assert line.startswith("strongarm: error: --rt u_maxx: unknown") and "'u_max'" in line


def test_export_help_says_the_output_folder_is_created_with_its_parents(tmp_path):
    sub = build_parser()._subparsers._group_actions[0].choices["export-c"]
    text = " ".join(sub.format_help().split())
    assert "its parent must exist" not in text and "created with any missing parents" in text


# ------------------------------------------------------------- item 12: coefficients as parameters
def test_paths_index_lists():
    assert split_path("human.S_h.num[2]") == ["human", "S_h", "num", 2]
    assert split_path("extender.G_e[0][1].den[0]") == ["extender", "G_e", 0, 1, "den", 0]
    with pytest.raises(ConfigError):
        split_path("human.S_h.num[-1]")


def test_set_a_transfer_function_coefficient_changes_the_model(capsys):
    path = _example_copy(IMPEDANCE_ARM)
    base = load_config(path)
    stiff = load_config(path, ["human.S_h.num[2]=80"])
    assert get_path(stiff.raw, "human.S_h.num") == [0.05, 1.5, 80]
    assert get_path(base.raw, "human.S_h.num") == [0.05, 1.5, 40.0]  # the base is not touched
    s0, s1 = build_system(base), build_system(stiff)
    assert s1.human.S_h(0.0) == pytest.approx(80.0) and s0.human.S_h(0.0) == pytest.approx(40.0)
    assert param_domain(stiff, "human.S_h.num[2]") == (-np.inf, np.inf, True)
    line = refused(capsys, "analyze", path, "--set", "human.S_h.num[3]=1")
    assert "--set human.S_h.num[3]" in line and "out of range" in line
    line = refused(capsys, "analyze", "kazerooni_part2", "--set", "human.S_h.num[0]=1")
    assert "unknown key human.S_h" in line


def test_spread_a_transfer_function_coefficient(capsys, tmp_path):
    path = _example_copy(IMPEDANCE_ARM)
    out = tmp_path / "b.csv"
    code, _, err = cli(capsys, "simulate", path, "--samples", "3", "--spread", "human.S_h.num[2]=30%",
                       "--duration", "0.5", "-o", str(out))
    assert code == 0, err
    rows = np.genfromtxt(out, delimiter=",", names=True)
    k = rows["humanS_hnum2"]
    assert np.all((k >= 28 - 1e-9) & (k <= 52 + 1e-9)) and len(set(k)) == 3
    # the static deflection under a unit push is 1/k: each sample ran with its own coefficient
    np.testing.assert_allclose(rows["y_e_final"], 1.0 / k, rtol=1e-3)


def test_gain_interval_of_a_coefficient(capsys):
    code, out, err = cli(capsys, "analyze", _example_copy(IMPEDANCE_ARM), "--gain", "human.S_h.num[2]", "--json")
    assert code == 0, err
    d = json.loads(out)
    lo, hi = d["exact"]["range"]
    assert lo <= 40.0 <= hi


# ------------------------------------------------------------- item 13: rotary servo-reflex arm
def _gadi_reference(p, s, d, rotary):
    """-F_e/y_e and F_e/theta_vd of Gadi eqs 3-7 written out by hand; rotary: la -> 1 (tau = E (theta_h - y))."""
    la = 1.0 if rotary else p["la"]
    z1, z2 = np.exp(-s * d["d1"]), np.exp(-s * d["d2"])
    H = p["J"] * s**2 + (p["B"] + p["K"] * p["Gv"] * z2) * s + p["K"] * (1 + p["Gp"] * z1)
    S = p["E"] * H / (H + p["E"] * la**2)
    U = p["E"] * la * p["K"] * (1 + p["Gp"] + p["Gv"] * s) / (H + p["E"] * la**2)
    return S, U


ARM = dict(J=0.05, B=1.5, K=10.0, Gp=3.0, Gv=0.05)


def test_rotary_arm_matches_gadi_with_a_torsional_flesh():
    d = {"d1": 0.03, "d2": 0.04}
    s = 1j * np.logspace(-1, 3, 40) + 0.3
    rot = Hm.servo_reflex(**ARM, E=2000.0, geometry="rotary", **d)
    S, U = _gadi_reference({**ARM, "E": 2000.0}, s, d, rotary=True)
    np.testing.assert_allclose(rot.S_h(s, rot.delays), S, rtol=1e-12)
    np.testing.assert_allclose(rot.U_h(s, rot.delays), U, rtol=1e-12)
    # with la = 1 the linear form is the same model, number for number
    lin1 = Hm.servo_reflex(**ARM, E=2000.0, la=1.0, **d)
    np.testing.assert_allclose(lin1.S_h(s, d), rot.S_h(s, d), rtol=1e-13)
    np.testing.assert_allclose(lin1.U_h(s, d), rot.U_h(s, d), rtol=1e-13)


def test_rotary_arm_is_the_linear_one_seen_at_the_joint():
    """A linear device at lever la seen from the joint: y = la y_rot, tau = la F, E_rot = E la^2, so
    S_rot = la^2 S_lin and U_rot = la U_lin; with the same E (not scaled) the models differ."""
    d = {"d1": 0.03, "d2": 0.04}
    s = 1j * np.logspace(-1, 3, 40) + 0.3
    la, E = 0.3, 2000.0
    lin = Hm.servo_reflex(**ARM, E=E, la=la, **d)
    rot = Hm.servo_reflex(**ARM, E=E * la**2, geometry="rotary", **d)
    np.testing.assert_allclose(rot.S_h(s, d), la**2 * lin.S_h(s, d), rtol=1e-12)
    np.testing.assert_allclose(rot.U_h(s, d), la * lin.U_h(s, d), rtol=1e-12)
    same_E = Hm.servo_reflex(**ARM, E=E, geometry="rotary", **d)
    assert np.max(np.abs(same_E.S_h(s, d) / (la**2 * lin.S_h(s, d)) - 1)) > 0.1


def ELBOW(geometry):
    return elbow_toml(geometry=geometry, environment='type = "spring_damper"\nC = 5.0\nK = 100.0')


def test_rotary_config_builds_the_la_1_system_and_refuses_mixed_forms(capsys, tmp_path):
    rot = build_system(load_config(write(tmp_path, "r.toml", ELBOW('geometry = "rotary"'))))
    lin = build_system(load_config(write(tmp_path, "l.toml", ELBOW("la = 1.0"))))
    assert rot.characteristic.terms.keys() == lin.characteristic.terms.keys()
    for k in rot.characteristic.terms:
        np.testing.assert_allclose(rot.characteristic.terms[k], lin.characteristic.terms[k], rtol=1e-13)
    assert "rad" in rot.human.description and "N m" in rot.human.description
    line = refused(capsys, "analyze", write(tmp_path, "m.toml", ELBOW('geometry = "rotary"\nla = 0.3')))
    assert line.startswith("strongarm: error: human: ") and "no arm length" in line
    line = refused(capsys, "analyze", write(tmp_path, "n.toml", ELBOW("")))
    assert line.startswith("strongarm: error: human: ") and "la" in line and "rotary" in line
    with pytest.raises(ModelError, match="no arm length"):
        Hm.servo_reflex(**ARM, E=1.0, la=0.3, geometry="rotary")
    line = refused(capsys, "analyze", "gadi2013", "--set", "human.geometry=rotary")
    assert "human" in line


def test_a_config_file_read_again_gives_its_new_contents_and_each_caller_its_own_copy(tmp_path):
    """The parsed TOML is kept by path, modification time and size (the designer loads the same
    file at every slider event): a file changed on disk is read again, even at the same time stamp
    or at the same size, and changing one loaded config's raw table changes no later load."""
    import os

    from strongarm.config import example_path

    p = tmp_path / "arm.toml"
    text = example_path("gadi2013").read_text()
    assert text.count("Kd = 65.0") == 1
    p.write_text(text)
    a = load_config(p)
    assert get_path(a.raw, "controller.Kd") == 65.0
    a.raw["controller"]["Kd"] = -12345.0  # a caller's change stays its own
    assert get_path(load_config(p).raw, "controller.Kd") == 65.0
    st = p.stat()
    p.write_text(text.replace("Kd = 65.0", "Kd = 7.5"))
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns))  # the same time stamp as before: the size differs
    assert get_path(load_config(p).raw, "controller.Kd") == 7.5
    p.write_text(text.replace("Kd = 65.0", "Kd = 66.0"))
    assert p.stat().st_size == st.st_size
    os.utime(p, ns=(st.st_atime_ns, st.st_mtime_ns + 1))  # the same size: the time stamp differs
    assert get_path(load_config(p).raw, "controller.Kd") == 66.0
