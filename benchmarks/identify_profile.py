"""Benchmark: the cost of the profile-likelihood intervals per fit, against the same fit without them.

For each case, the median wall time of ``--repeat`` fits with ``profile="never"`` (the baseline: the
Jacobian intervals only), ``"auto"`` (the default: every linearised end checked, the doubtful
parameters profiled) and ``"always"``, their ratio to the baseline, and the re-optimisations
(refits) and residual evaluations the profile spent:

1. ``human.impedance`` with a delay, 12 bins, 30 % noise of known std (the coverage test's case).
2. The servo-reflex arm with ``la, J, Gv`` fixed (6 free, K~Gp~d1 correlated beyond 0.99), 200 bins,
   0.5 % relative noise (the chain test's first person; the linearised intervals miss the truth).
3. The same arm with only ``la`` fixed (8 free), 1 % noise of known std, both delays 25 ms: a
   many-minima fit (the 25/50 ms delay test's first recording), the expensive case.

    python benchmarks/identify_profile.py [--repeat 3] [--skip-8]   (quote ``uptime``: 2 shared cores)
"""

import argparse
import statistics
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))


def noise(rng, std, n):
    return std / np.sqrt(2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


def cases(skip8):
    from strongarm.identify.data import FrequencyData
    from strongarm.identify.models import make_model, servo_reflex_response

    w = np.logspace(-0.5, 1.0, 12)
    s = 1j * w
    H0 = (0.143 * s**2 + s + 3.0) * np.exp(-0.03 * s)
    std = 0.3 * np.abs(H0)
    d = FrequencyData(w, H0 + noise(np.random.default_rng(20261217), std, w.size), std=std)
    yield "impedance+delay, 4 free", make_model("human.impedance", d, delay=True), d, {}, 1
    w = np.logspace(-1, 2.5, 200)
    p = [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.05, 0.04]
    rng = np.random.default_rng(7)
    H = servo_reflex_response(p, w) * (1 + 0.005 * (rng.standard_normal(200) + 1j * rng.standard_normal(200)))
    yield "servo-reflex, 6 free", make_model("human.servo_reflex"), FrequencyData(w, H), \
        {"la": 0.35, "J": 0.1, "Gv": 0.3}, 4
    if not skip8:
        w = np.logspace(-1, 2, 200)
        H0 = servo_reflex_response([0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.025, 0.025], w)
        std = 0.01 * np.abs(H0)
        d = FrequencyData(w, H0 + noise(np.random.default_rng(11), std, w.size), std=std)
        yield "servo-reflex, 8 free", make_model("human.servo_reflex"), d, {"la": 0.35}, 4


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--skip-8", action="store_true", help="skip the expensive 8-parameter case")
    a = ap.parse_args()
    from strongarm.identify.fit import fit

    print(f"{'case':<26} {'never (baseline)':>17} {'auto':>16} {'always':>16}  refits/nfev (auto)")
    for name, m, d, fixed, starts in cases(a.skip_8):
        t = {}
        for mode in ("never", "auto", "always"):
            ts = []
            for _ in range(a.repeat):
                t0 = time.perf_counter()
                r = fit(m, d, fixed=fixed, n_starts=starts, profile=mode)
                ts.append(time.perf_counter() - t0)
            t[mode] = (statistics.median(ts), r)
        base = t["never"][0]
        pa = t["auto"][1].profile
        print(f"{name:<26} {base:>15.3f} s {t['auto'][0]:>8.3f} s x{t['auto'][0] / base:<5.1f} "
              f"{t['always'][0]:>8.3f} s x{t['always'][0] / base:<5.1f}  {pa.refits}/{pa.nfev}")


if __name__ == "__main__":
    main()
