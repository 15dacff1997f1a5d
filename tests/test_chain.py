"""The whole chain, through the CLI as a user runs it: measure -> identify -> design -> verify ->
simulate -> export -> run.

Three people are "measured": the frequency response of their servo-reflex arm (Gadi et al. eqs
3-7, each with their own stiffness, reflex gain and delays) is evaluated with the project's block
model (solved by its diagram, not the identification's closed form) and recorded with 0.5 %
complex noise.  `identify` fits each recording and writes the people table and a config; `design`
finds the largest K_A stable for every identified person with a delay margin, the 1 kHz sampled
loop and an abscissa margin; the true people are checked stable with it; the designed config
then goes through `analyze`, `simulate`, `export-c`, and the compiled C runtime closes the loop in
co-simulation.  Every hand-off is a file the next command reads as it is.
"""

import csv
import json
import shutil

import numpy as np
import pytest

from strongarm.cli import main
from strongarm import cosim
from strongarm.analysis.exact import stability
from strongarm.analysis.sampled import sampled_stability
from strongarm.config import build_system, get_path, load_config
from strongarm.export import HEADER_NAME, SOURCE_NAME, design_from_config

from recordings import KEYS, servo_frf_csv

# (J, B, K, Gp, Gv, E, la, d1, d2) of each person, SI units
PEOPLE = [
    (0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.050, 0.040),
    (0.1, 0.89, 5.5, 2.4, 0.3, 920.0, 0.35, 0.045, 0.035),
    (0.1, 0.89, 3.0, 1.6, 0.3, 920.0, 0.35, 0.060, 0.050),
]
needs_cc = pytest.mark.skipif(shutil.which("cc") is None and shutil.which("gcc") is None, reason="no C compiler")


def run(capsys, *args):
    code = main([str(a) for a in args])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture(scope="module")
def chain(tmp_path_factory):
    return tmp_path_factory.mktemp("chain")


@needs_cc
def test_measure_identify_design_verify_simulate_export_run(chain, capsys):
    rng = np.random.default_rng(7)
    data = []
    for i, p in enumerate(PEOPLE):
        data.append(chain / f"person{i}.csv")
        servo_frf_csv(data[-1], p, rng)

    # identify: one fit per recording (arm length, inertia and velocity-reflex gain measured
    # apart and fixed, as Gadi et al. take them from the literature), the people table, and a
    # config with person 0's arm
    fix = ["--fix", "la=0.35", "--fix", "J=0.1", "--fix", "Gv=0.3"]
    people = chain / "people.csv"
    code, out, err = run(capsys, "identify", *data, "--model", "human.servo_reflex", *fix,
                         "--people-out", people, "--json")
    assert code == 0, err
    rows = list(csv.DictReader(people.open()))
    assert len(rows) == len(PEOPLE)
    for row in rows:
        assert {"human.K", "human.Gp", "human.d1", "human.d2", "human.E"} <= set(row)
    fitted = chain / "fitted.toml"
    code, out, err = run(capsys, "identify", data[0], "--model", "human.servo_reflex", *fix,
                         "--into", "gadi2013", "-o", fitted, "--json")
    assert code == 0, err
    assert json.loads(out)["vaf_pct"] > 99.9
    cfg = load_config(fitted)
    assert get_path(cfg.raw, "human.J") == 0.1 and get_path(cfg.raw, "human.E") == pytest.approx(920.0, rel=0.01)

    # design: the largest K_A stable for every identified person, with an equal-delay margin of
    # 0.1 s, at 1 kHz, and an abscissa margin of 0.05 1/s (continuous and sampled) for what the
    # identification missed: without it the design sits on the sampled boundary of the identified
    # people and one true person is unstable at 1 kHz (1 - |z| = -1.6e-5 when this test was written)
    designed = chain / "design.toml"
    code, out, err = run(capsys, "design", fitted, "--tune", "controller.KA=1:300", "--people", people,
                         "--rate", "1000", "--delay-margin", "0.1", "--abscissa", "0.05", "--seed", "1", "-o", designed,
                         "--json")
    assert code == 0, err
    d = json.loads(out)
    KA = d["design"]["controller.KA"]
    assert 1 < KA < 300
    assert all(r["holds"] for r in d["requirements"]), d["requirements"]
    assert d["verified"]["simulated"]["unstable"] == 0

    # verify: the designed config as the CLI reads it, then every identified person AND every true
    # person with the designed K_A, in continuous time (exact) and in the 1 kHz sampled loop
    code, out, err = run(capsys, "analyze", designed, "--rate", "1000", "--json")
    assert code == 0, err
    a = json.loads(out)
    assert a["stable"] is True and a["sampled"]["stable"] is True
    true_rows = [{f"human.{k}": v for k, v in zip(KEYS, p)} for p in PEOPLE]
    for row in rows + true_rows:
        sets = [f"{k}={row[k]}" for k in row if k.startswith("human.")]
        system = build_system(load_config(designed, sets=sets))
        assert stability(system).stable, row
        assert sampled_stability(system, 1e-3, margins=False).stable, row
    # the design is the most amplification, not just a stable one: a requirement binds (its margin
    # is zero to the boundary search's tolerance; at 1 kHz any 1 - |z| is below 1e-3, so a looser
    # threshold would hold for every design)
    binding = [r for r in d["requirements"] if r["holds"] and r["margin"] is not None and abs(r["margin"]) < 1e-9]
    assert binding, d["requirements"]

    # simulate the config's manoeuvre with the designed controller at 1 kHz
    code, out, err = run(capsys, "simulate", designed, "--Ts", "0.001", "--json")
    assert code == 0, err
    assert json.loads(out)["verdict"] is True

    # export and run: the compiled runtime in the loop gives the sampled simulation
    outdir = chain / "c"
    code, out, err = run(capsys, "export-c", designed, "--rate", "1000", "-o", outdir)
    assert code == 0, err
    assert sorted(p.name for p in outdir.iterdir()) == sorted([HEADER_NAME, SOURCE_NAME])
    dcfg = load_config(designed)
    design = design_from_config(dcfg, 1000.0)
    base = design.runtime_config()
    proof = design.runtime_config(cosim.transparent_overrides(base))
    prep = cosim.prepare(dcfg, 1000.0)
    ref = cosim.reference_run(prep)
    loop, log, _ = cosim.runtime_run(prep, proof)
    assert not cosim.supervisor_interventions(log)
    for k, v in ref.signals.items():
        peak = float(np.max(np.abs(v)))
        if peak > 0:
            assert float(np.max(np.abs(loop.signals[k] - v))) <= 1e-9 * peak, k
