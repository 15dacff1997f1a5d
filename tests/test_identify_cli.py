"""`strongarm identify`: JSON, fitted configs that load and analyse, people tables, figures, bad data."""

import csv
import json

import numpy as np
import pytest

from strongarm.cli import main
from strongarm.config import build_system, load_config
from strongarm.identify.cli import MAX_BOOTSTRAP


def sh_fm(I1, g, ph, k, w):
    s = 1j * w
    return 1.0 / (1.0 / I1 + 1.0 / (g * s**2 + ph * s + k))


def write_freq(path, w, H, extra=None, polar=False):
    cols = {"w_rad_s": w}
    if polar:
        cols.update(mag=np.abs(H), phase_deg=np.rad2deg(np.angle(H)))
    else:
        cols.update(re=H.real, im=H.imag)
    cols.update(extra or {})
    with open(path, "w", newline="") as fh:
        wr = csv.writer(fh)
        wr.writerow(list(cols))
        for row in zip(*cols.values()):
            wr.writerow([repr(float(v)) for v in row])
    return str(path)


def person(tmp_path, name="p.csv", I1=200.0, g=0.36, ph=1.5, seed=0, noise=0.02, polar=False):
    w = np.logspace(-0.3, 2, 60)
    H = sh_fm(I1, g, ph, 0.0, w)
    rng = np.random.default_rng(seed)
    std = noise * np.abs(H)
    Hn = H + std / np.sqrt(2) * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size))
    return write_freq(tmp_path / name, w, Hn, {"std": std}, polar=polar)


def one_line_error(capsys, argv, match):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    assert match in err, err
    return err


def test_json_has_the_documented_keys(tmp_path, capsys):
    data = person(tmp_path)
    assert main(["identify", data, "--model", "human.flesh_muscle", "--fix", "kappa=0", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for k in ("model", "parameters", "vaf_pct", "nrmse", "order", "delay_s", "n_bins", "n_samples", "notes"):
        assert k in d
    assert d["model"] == "human.flesh_muscle" and d["n_bins"] == 60
    p = d["parameters"]["I_m1"]
    assert set(p) >= {"value", "ci95", "unit"} and p["unit"] == "lbf/rad"
    assert p["ci95"][0] < 200.0 < p["ci95"][1] or abs(p["value"] - 200) < 10
    assert d["parameters"]["kappa"]["fixed"] is True


def test_polar_columns_and_renamed_columns(tmp_path, capsys):
    w = np.logspace(0, 2, 40)
    H = sh_fm(200.0, 0.36, 1.5, 0.0, w)
    path = tmp_path / "r.csv"
    with open(path, "w") as fh:
        fh.write("omega,real,imag\n")
        for a, b, c in zip(w, H.real, H.imag):
            fh.write(f"{float(a)!r},{float(b)!r},{float(c)!r}\n")
    assert main(["identify", str(path), "--model", "human.flesh_muscle", "--fix", "kappa=0", "--json",
                 "--columns", "w_rad_s=omega,re=real", "--columns", "im=imag"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameters"]["gamma"]["value"] == pytest.approx(0.36, rel=1e-6)
    polar = person(tmp_path, "polar.csv", noise=1e-9, polar=True)
    assert main(["identify", polar, "--model", "human.flesh_muscle", "--fix", "kappa=0", "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["parameters"]["phi"]["value"] == pytest.approx(1.5, rel=1e-5)


def test_into_writes_a_config_that_loads_and_analyses(tmp_path, capsys):
    data = person(tmp_path)
    out = tmp_path / "fitted.toml"
    assert main(["identify", data, "--model", "human.flesh_muscle", "--fix", "kappa=0", "--into",
                 "kazerooni_part2", "-o", str(out)]) == 0
    cfg = load_config(out)
    assert cfg.model.human.type == "flesh_muscle"
    assert cfg.model.human.I_m1 == pytest.approx(200.0, rel=0.05)
    assert cfg.model.extender.loop.K1 == 0.01  # the rest of the config is kept
    build_system(cfg)
    capsys.readouterr()
    assert main(["analyze", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["stable"] is True
    # never overwrite without --force
    one_line_error(capsys, ["identify", data, "--model", "human.flesh_muscle", "--into", "kazerooni_part2",
                            "-o", str(out)], "exists; use --force")


def test_actuator_into_part2_replaces_only_the_fitted_three(tmp_path, capsys):
    w = np.logspace(0, 2, 60)
    s = 1j * w
    H = 500.0 / (s**2 / 30.0**2 + 2 * 0.5 * s / 30.0 + 1)
    data = write_freq(tmp_path / "gp.csv", w, H)
    out = tmp_path / "act.toml"
    assert main(["identify", data, "--model", "actuator", "--into", "kazerooni_part2", "-o", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameters"]["omega_e"]["value"] == pytest.approx(30.0, rel=1e-6)
    a = load_config(out).model.extender.actuator
    assert (a.Kq_over_Dm, a.omega_e, a.zeta_e) == pytest.approx((500.0, 30.0, 0.5), rel=1e-6)
    assert a.Kp_over_Dm2 == 139e-7


def test_several_people_write_the_people_table(tmp_path, capsys):
    files = [person(tmp_path, f"p{i}.csv", I1=I1, g=g, seed=i) for i, (I1, g) in enumerate([(150, 0.3), (200, 0.36), (260, 0.45)])]
    table = tmp_path / "people.csv"
    assert main(["identify", *files, "--model", "human.flesh_muscle", "--fix", "kappa=0", "--people-out",
                 str(table), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert len(d["fits"]) == 3
    rows = list(csv.DictReader(open(table)))
    assert list(rows[0]) == ["human.I_m1", "human.gamma", "human.phi", "human.kappa"]
    assert [float(r["human.I_m1"]) for r in rows] == pytest.approx([150, 200, 260], rel=0.05)
    lo, hi = d["population"]["covering_ci95"]["human.I_m1"]
    assert lo < 150 and hi > 260
    assert any(o.startswith("human.gamma=") for o in d["population"]["human_options"])


def test_png_is_written(tmp_path, capsys):
    data = person(tmp_path)
    png = tmp_path / "fit.png"
    assert main(["identify", data, "--model", "human.flesh_muscle", "--png", str(png)]) == 0
    assert png.stat().st_size > 10000


def test_time_series_instrumented_with_comparison_figure(tmp_path, capsys):
    import test_identify as T

    rng = np.random.default_rng(3)
    d = T._closed_loop_record(rng, P=1024, reps=24, uh_amp=0.5)
    path = tmp_path / "ts.csv"
    with open(path, "w") as fh:
        fh.write("t,r,y_e,f_eh\n")
        for row in zip(d.t, d.signals["r"], d.signals["y_e"], d.signals["f_eh"]):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    png = tmp_path / "ts.png"
    assert main(["identify", str(path), "--model", "human.flesh_muscle", "--fix", "kappa=0", "--instrument", "r",
                 "--segment", "1024", "--overlap", "0", "--window", "boxcar", "--band", "2:150", "--min-coherence",
                 "0", "--bootstrap", "0", "--png", str(png), "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["n_samples"] == 1024 * 24 and j["vaf_domain"] == "time"
    assert j["parameters"]["I_m1"]["value"] == pytest.approx(200, rel=0.05)
    assert png.exists()


def test_tf_order_selection_and_overfit_flag(tmp_path, capsys):
    w = np.logspace(-1, 2, 100)
    s = 1j * w
    rng = np.random.default_rng(2)
    H = 20 * (s + 5) / ((s + 1) * (s**2 + 6 * s + 100)) * (1 + 0.01 * (rng.standard_normal(100) + 1j * rng.standard_normal(100)) / np.sqrt(2))
    data = write_freq(tmp_path / "tf.csv", w, H)
    assert main(["identify", data, "--model", "tf:3/4", "--select-order", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["order"] == [1, 3] and d["order_selection"]["chosen"] == [1, 3]
    assert main(["identify", data, "--model", "tf:3/4", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["order"] == [3, 4] and d["overfit"]
    assert any(n.startswith("over-fit") for n in d["notes"])


# ----------------------------------------------------------------- bad data: exit 2, one line
def test_bad_data_exits_2_with_one_line(tmp_path, capsys):
    ok = person(tmp_path)
    short = write_freq(tmp_path / "short.csv", np.array([1.0, 2.0]), np.array([1 + 1j, 2 + 1j]))
    one_line_error(capsys, ["identify", short, "--model", "human.flesh_muscle"], "too short")
    (tmp_path / "nan.csv").write_text("w_rad_s,re,im\n1,1,1\n2,nan,1\n3,1,1\n4,1,1\n")
    one_line_error(capsys, ["identify", str(tmp_path / "nan.csv"), "--model", "actuator"], "non-finite value")
    (tmp_path / "text.csv").write_text("w_rad_s,re,im\n1,1,1\n2,x,1\n3,1,1\n")
    one_line_error(capsys, ["identify", str(tmp_path / "text.csv"), "--model", "actuator"], "non-numeric value 'x'")
    (tmp_path / "dec.csv").write_text("w_rad_s,re,im\n1,1,1\n3,1,1\n2,1,1\n4,1,1\n")
    one_line_error(capsys, ["identify", str(tmp_path / "dec.csv"), "--model", "actuator"], "frequency does not increase")
    t = np.arange(200) * 1e-3
    t[100] = t[99]
    (tmp_path / "time.csv").write_text("t,y_e,f_eh\n" + "".join(f"{float(a)!r},{float(np.sin(a))!r},{float(np.cos(a))!r}\n" for a in t))
    one_line_error(capsys, ["identify", str(tmp_path / "time.csv"), "--model", "human.flesh_muscle"],
                   "time does not increase")
    w = np.logspace(0, 2, 20)
    low = write_freq(tmp_path / "low.csv", w, sh_fm(200, 0.36, 1.5, 0, w), {"coherence": np.full(20, 0.1)})
    one_line_error(capsys, ["identify", low, "--model", "human.flesh_muscle"], "coherence below 0.5 in every bin")
    few = write_freq(tmp_path / "few.csv", w[:4], sh_fm(200, 0.36, 1.5, 0, w[:4]))
    one_line_error(capsys, ["identify", few, "--model", "human.servo_reflex", "--fix", "la=0.35"],
                   "cannot determine 8 parameters")
    one_line_error(capsys, ["identify", ok, "--model", "human.servo_reflex"], "--fix la")
    one_line_error(capsys, ["identify", ok, "--model", "human.spring"], "unknown model")
    one_line_error(capsys, ["identify", ok, "--model", "tf:x/2"], "tf:NZ/NP")
    one_line_error(capsys, ["identify", ok, "--model", "human.flesh_muscle", "-o", str(tmp_path / "x.toml")],
                   "needs --into")
    one_line_error(capsys, ["identify", ok, "--model", "tf:1/2", "--into", "kazerooni_part2", "-o",
                            str(tmp_path / "x.toml")], "no block")
    one_line_error(capsys, ["identify", str(tmp_path / "missing.csv"), "--model", "actuator"], "not found")
    one_line_error(capsys, ["identify", ok, "--model", "human.flesh_muscle", "--fix", "I_m1=-3"], "must be > 0")
    one_line_error(capsys, ["identify", ok, "--model", "human.flesh_muscle", "--people-out",
                            str(tmp_path / "pp.csv")], "several DATA files")


def test_servo_reflex_into_the_gadi_config_analyses_with_the_fitted_delays(tmp_path, capsys):
    from strongarm.identify.models import servo_reflex_response

    w = np.logspace(-1, 2, 120)
    p = [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.03, 0.06]
    data = write_freq(tmp_path / "arm.csv", w, servo_reflex_response(p, w))
    out = tmp_path / "gadi_fitted.toml"
    # la is taken from the config (0.35 m): not identifiable from S_h
    assert main(["identify", data, "--model", "human.servo_reflex", "--into", "gadi2013", "-o", str(out), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["parameters"]["la"]["fixed"] is True
    assert d["delay_s"] == pytest.approx({"d1": 0.03, "d2": 0.06}, rel=1e-6)
    h = load_config(out).model.human
    assert (h.d1, h.d2, h.Gp) == pytest.approx((0.03, 0.06, 2.0), rel=1e-6)
    assert main(["delays", str(out), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["configured_delays_s"] == pytest.approx({"d1": 0.03, "d2": 0.06})


def test_time_domain_refinement_from_the_cli(tmp_path, capsys):
    """--time-domain on a noise-free tf:1/3 + delay recording (lsim, first-order hold): the JSON says
    residual = time and the parameters are the truth to 1e-6; on a frequency response it exits 2."""
    import test_identify_time as TT

    d, truth = TT._tf_record(0.0237, 0.0, np.random.default_rng(3))
    path = tmp_path / "u_y.csv"
    with open(path, "w") as fh:
        fh.write("t,u,y\n")
        for row in zip(d.t, d.signals["u"], d.signals["y"]):
            fh.write(",".join(repr(float(v)) for v in row) + "\n")
    assert main(["identify", str(path), "--model", "tf:1/3", "--delay", "--segment", "1024", "--band", "0:314",
                 "--bootstrap", "0", "--time-domain", "--json"]) == 0
    j = json.loads(capsys.readouterr().out)
    assert j["residual"] == "time"
    got = [j["parameters"][k]["value"] for k in ("num[0]", "num[1]", "den[1]", "den[2]", "den[3]", "delay")]
    np.testing.assert_allclose(got, truth, rtol=1e-6)
    assert main(["identify", person(tmp_path), "--model", "human.flesh_muscle", "--time-domain"]) == 2
    assert "--time-domain" in capsys.readouterr().err


def test_json_and_report_carry_the_profile_intervals(tmp_path, capsys):
    """A strongly correlated servo-reflex recording (the chain test's first person): `--json` keeps
    `ci95` as [lo, hi] and says per parameter which kind each interval is (`ci_method`, `interval`),
    with the profile's end kinds and the Delta chi^2 at the linearised ends; `--profile never` gives
    the Jacobian intervals; the text report names each interval's kind."""
    from recordings import servo_frf_csv

    f = tmp_path / "arm.csv"
    servo_frf_csv(f, [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.050, 0.040], np.random.default_rng(7))
    fix = ["--fix", "la=0.35", "--fix", "J=0.1", "--fix", "Gv=0.3"]
    assert main(["identify", str(f), "--model", "human.servo_reflex", *fix, "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert set(d["ci_method"]) == {"B", "K", "Gp", "E", "d1", "d2"}
    K = d["parameters"]["K"]
    assert d["ci_method"]["K"] == K["interval"] == "profile" and len(K["ci95"]) == 2
    assert K["ci95"][0] <= 4.0 <= K["ci95"][1]
    assert K["profile"]["end_kind"] == ["root", "root"]
    thr = d["profile"]["threshold_dchi2"]  # the linearisation fails: its ends are far off the threshold
    assert any(abs(x / thr - 1) > 0.5 for x in K["profile"]["dchi2_at_linearised_ends"]), K["profile"]
    assert d["profile"]["mode"] == "auto" and d["profile"]["refits"] > 0
    assert any(n.startswith("intervals: profile likelihood for") for n in d["notes"])
    assert main(["identify", str(f), "--model", "human.servo_reflex", *fix, "--json", "--profile", "never"]) == 0
    d0 = json.loads(capsys.readouterr().out)
    assert d0["ci_method"]["K"] == "jacobian" and d0["profile"] is None
    assert not d0["parameters"]["K"]["ci95"][0] <= 4.0 <= d0["parameters"]["K"]["ci95"][1]
    assert main(["identify", str(f), "--model", "human.servo_reflex", *fix]) == 0
    out = capsys.readouterr().out
    assert any(line.split()[0] == "K" and line.endswith("(profile)") for line in out.splitlines() if line.strip())


@pytest.mark.parametrize("extra,match", [
    (["--seed", "-1"], "--seed: must be an integer from 0 to 2^32 - 1"),
    (["--seed", "4294967296"], "--seed: must be an integer from 0 to 2^32 - 1"),
    (["--starts", "0"], "--starts: must be an integer from 1 to"),
    (["--bootstrap", "100000000"], f"--bootstrap: N must be from 0 to {MAX_BOOTSTRAP}"),
    (["--window", "foo"], "--window: not a window scipy.signal.get_window takes"),
    (["--window", "kaiser"], "--window: not a window"),  # needs a parameter
    (["--png", "/proc/strongarm-no-such.png"], "/proc/strongarm-no-such.png: cannot be written"),
])
def test_options_the_fit_would_fail_on_are_refused_first(tmp_path, capsys, extra, match):
    """Found by fuzzing: each exited 1 from deep inside scipy, an unwritable path when the figure
    was saved, or ran for hours (a 1e8-refit bootstrap)."""
    import os

    if extra[0] == "--png" and not os.path.isdir("/proc"):
        pytest.skip("needs a folder where files cannot be created (Linux /proc)")
    one_line_error(capsys, ["identify", person(tmp_path), "--model", "human.flesh_muscle", "--fix", "kappa=0", *extra],
                   match)


def test_a_time_series_whose_spectra_overflow_is_refused(tmp_path, capsys):
    t = np.arange(2000) * 1e-3
    rng = np.random.default_rng(0)
    path = tmp_path / "huge.csv"
    np.savetxt(path, np.column_stack([t, 1e298 * rng.standard_normal(t.size), 1e300 * rng.standard_normal(t.size)]),
               delimiter=",", header="t,r,y_e", comments="")
    one_line_error(capsys, ["identify", str(path), "--model", "tf:1/2", "--columns", "input=r,output=y_e"],
                   "no usable frequency bin")
