"""``strongarm design``: JSON keys, the designed config read back, bad requests (exit 2, one line)."""

import json
import subprocess
import sys

import pytest

from strongarm.analysis import analyze
from strongarm.analysis.exact import stable_interval
from strongarm.config import load_config


def run(*args, cwd=None):
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "design", *args], capture_output=True, text=True,
                       cwd=cwd, timeout=600)
    return p.returncode, p.stdout, p.stderr


def test_json_has_the_documented_keys_and_the_written_config_is_complete(tmp_path, part2_constrained):
    out = tmp_path / "design.toml"
    code, stdout, err = run("kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=1:200",
                            "--json", "-o", str(out))
    assert code == 0, err
    d = json.loads(stdout)
    for k in ("design", "objective", "worst_person", "requirements", "verified", "notes"):
        assert k in d
    assert set(d["objective"]) >= {"kind", "value"}
    assert d["objective"]["kind"] == "static"
    r = d["requirements"][0]
    assert set(r) >= {"name", "holds", "margin", "method"} and r["holds"] and r["method"] == "exact"
    assert d["verified"]["spectral"]["unstable"] == 0
    assert d["verified"]["simulated"] == {**d["verified"]["simulated"], "samples": 1, "unstable": 0}
    Kh = d["design"]["compensator.Kh"]
    assert Kh == pytest.approx(stable_interval(part2_constrained, "compensator.Kh").range[1], rel=1e-6)
    # the written config: analyze takes it as it is, with the designed value and a stable verdict
    cfg = load_config(str(out))
    assert cfg.raw_value("compensator.Kh") == Kh
    a = analyze(cfg, gain="compensator.Kh", include_variants=False)
    assert a.stability.stable
    assert a.amplification.static == pytest.approx(d["objective"]["value"], rel=1e-12)
    # and the other commands too
    for cmd in (["simulate", str(out), "--json", "--duration", "1"],):
        p = subprocess.run([sys.executable, "-m", "strongarm.cli", *cmd], capture_output=True, text=True)
        assert p.returncode == 0, p.stderr
    # at the continuous stability edge the 1 kHz sampled loop is unstable: export-c refuses it ...
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "export-c", str(out), "-o", str(tmp_path / "c")],
                       capture_output=True, text=True)
    assert p.returncode == 2 and "sampled closed loop is unstable" in p.stderr
    # ... and a design that requires the sampled loop at 1 kHz has a smaller K_h
    out2 = tmp_path / "design_1khz.toml"
    code, stdout, err = run("kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=1:200",
                            "--rate", "1000", "--json", "-o", str(out2))
    assert code == 0, err
    d2 = json.loads(stdout)
    assert d2["design"]["compensator.Kh"] < Kh
    assert [r["name"] for r in d2["requirements"]] == ["stability", "sampled loop (1000 Hz, zoh)"]
    assert d2["requirements"][1]["holds"] and d2["requirements"][1]["method"] == "exact"
    # never overwrites without --force
    code, _, err = run("kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=1:200", "-o", str(out))
    assert code == 2 and "--force" in err


@pytest.mark.parametrize("args, message", [
    (["kazerooni_part2", "--variant", "constrained"], "--tune: give at least one design variable"),
    (["kazerooni_part2", "--tune", "compensator.Kx=1:2"], "--tune compensator.Kx"),
    (["kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=-1:200"], "leave the parameter's domain"),
    (["kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=5:1"], "lo < hi"),
    (["kazerooni_part2", "--tune", "compensator.Kh=1:200"], "--objective: the objective is 0"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--delay-margin", "0.5"],
     "no design in the bounds meets delay margin"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--human", "human.K=1:2:3"], "--human: expected KEY=LO:HI"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--human", "human.J=-150%:+10%"], "--human human.J"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--human", "controller.KA=1:3"], "is both a design variable"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--pareto", "3"], "--pareto: needs --delay-margin"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--compute-delay"], "--compute-delay: needs --rate"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--pareto-spread", "3"], "--pareto-spread: needs a --human box"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--objective", "delay_margin"], "give --amplification A"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--rate", "-5"], "--rate"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--objective", "band:x"], "--objective: band:W needs a number"),
    (["kazerooni_part2", "--variant", "constrained", "--tune", "compensator.Kh=1:200", "--delay-margin", "0.1"],
     "--delay-margin: the model has no reflex delays"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--limits"], "--limits"),
    (["gadi2013", "--tune", "controller.KA=1:300", "--people", "nope.csv"], "--people: file not found"),
])
def test_bad_requests_exit_2_with_one_line(args, message):
    code, out, err = run(*args)
    assert code == 2, (out, err)
    assert err.count("\n") == 1 and "Traceback" not in err
    assert message in err


def test_people_table_every_row_is_checked(tmp_path):
    f = tmp_path / "people.csv"
    f.write_text("human.K,human.B\n3.0,0.8\n4.5,1.0\n4.0,0.89\n")
    toml = tmp_path / "fad.toml"
    code, out, err = run("gadi2013", "--tune", "controller.KA=1:300", "--people", str(f), "--delay-margin", "0.14",
                         "--rate", "1000", "--json", "--samples", "3", "-o", str(toml))
    assert code == 0, err
    d = json.loads(out)
    dm = next(r for r in d["requirements"] if r["name"].startswith("delay margin"))
    assert dm["method"] == "exact" and dm["where"] == "table"  # a finite table: every row analysed exactly
    assert dm["worst_person"] == {"human.K": 4.5, "human.B": 1.0}
    assert dm["margin"] >= 0
    sl = next(r for r in d["requirements"] if r["name"].startswith("sampled loop"))
    # here the 1 kHz loop binds (KA below its bound, the sampled margin at the boundary)
    assert d["design"]["controller.KA"] < 300 and sl["margin"] == pytest.approx(0.0, abs=1e-9)
    assert d["verified"]["simulated"]["samples"] == 3 and d["verified"]["simulated"]["unstable"] == 0
    # the designed config goes to the delay analysis as it is: its critical delay is at least D for the
    # configured (nominal) person, who is softer than the worst row
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "delays", str(toml), "--json"], capture_output=True,
                       text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["critical_delay_s"] >= 0.14
    p = subprocess.run([sys.executable, "-m", "strongarm.cli", "export-c", str(toml), "-o", str(tmp_path / "c")],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr


def test_pareto_json_and_figure(tmp_path):
    png = tmp_path / "front.png"
    code, out, err = run("gadi2013", "--tune", "controller.KA=1:300", "--delay-margin", "0.12", "--pareto", "2",
                         "--samples", "2", "--json", "--png", str(png))
    assert code == 0, err
    d = json.loads(out)
    P = d["pareto"]
    assert [p["delay_margin_s"] for p in P] == pytest.approx([0.18, 0.06])
    assert P[0]["objective"] <= P[1]["objective"]
    for p in P:
        assert set(p) >= {"delay_margin_s", "objective", "design"} and p["holds"]
        assert p["verified"]["spectral"]["unstable"] == 0 and p["verified"]["simulated"]["unstable"] == 0
    assert png.stat().st_size > 1000
