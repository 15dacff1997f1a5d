"""Benchmark: identification speed and result against scipy ``curve_fit``, side by side, medians of repeats.

1. The servo-reflex arm of Gadi et al. with both reflex delays (d1 = 25 ms, d2 = 50 ms) on 200
   frequency bins (0.1-100 rad/s, 0.1 % complex noise; at 1 % the position-reflex delay is not
   resolved and both fits land on the same minimum below the truth's chi^2): strongarm's fit (multi-start, log space,
   analytic Jacobian, intervals; target < 1 s) against ``scipy.optimize.curve_fit`` on the same
   model written as a user would (stacked real/imaginary parts, raw parameters, finite-difference
   Jacobian), started from the literature values scaled by 1.3 and both delays at 30 ms.
2. A 60 s, 1 kHz time series through a 4th-order transfer function with a 20 ms delay (white input,
   5 % output noise): strongarm's Welch H1 estimate + ``tf:1/4 --delay`` fit (target < 1 s)
   against ``curve_fit`` on the same H1 data with the same model in raw coefficients, started from
   a generic guess (unit coefficients, 10 ms); and the spectral fit followed by the time-domain
   output-error refinement (:mod:`strongarm.identify.timefit`, exact first-order-hold discretisation,
   Jacobian by sensitivity filtering: one simulation and one filter per pole per iteration) on the
   60 000 samples, which removes the Welch estimate's leakage bias.  Its trust-region steps take an SVD
   of the 60 000 x 7 Jacobian, which multi-threaded BLAS slows 4x on a loaded 2-core machine: quote
   the figure with ``OPENBLAS_NUM_THREADS=1`` there too.

For each: the median wall time of ``--repeat`` runs and the largest relative parameter error
(for the transfer function: of its poles), ours and the baseline's.

    python benchmarks/identify.py [--repeat 5]      (quote ``uptime`` with the figures: 2 shared cores)
"""

import argparse
import statistics
import time

import numpy as np


def median_time(fn, repeat):
    ts, out = [], None
    for _ in range(repeat):
        t = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t)
    return statistics.median(ts), out


NOISE = 0.001  # complex noise, fraction of |S_h| (at 1 % the position-reflex delay d1 is not resolved)


def servo_case(repeat):
    from scipy.optimize import curve_fit

    from strongarm.identify.data import FrequencyData
    from strongarm.identify.fit import fit
    from strongarm.identify.models import make_model, servo_reflex_response

    p = np.array([0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.025, 0.05])
    w = np.logspace(-1, 2, 200)
    H0 = servo_reflex_response(p, w)
    rng = np.random.default_rng(1)
    std = NOISE * np.abs(H0)
    H = H0 + std / np.sqrt(2) * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size))
    data = FrequencyData(w, H, std=std)
    model = make_model("human.servo_reflex")
    # the fit with Jacobian intervals (like for like: curve_fit checks no interval), and the default,
    # which also checks each interval by the profile likelihood (identify/profile.py)
    t_ours, r = median_time(lambda: fit(model, data, fixed={"la": 0.35}, profile="never"), repeat)
    t_prof, _ = median_time(lambda: fit(model, data, fixed={"la": 0.35}), repeat)
    ours = np.array([r.parameters[k].value for k in ("J", "B", "K", "Gp", "Gv", "E", "d1", "d2")])

    def user_model(ww, J, B, K, Gp, Gv, E, d1, d2):  # as a user writes it from Gadi et al. eqs 3-7
        s = 1j * ww[: ww.size // 2]
        M = J * s**2 + B * s + K * (1 + Gp * np.exp(-s * d1) + Gv * s * np.exp(-s * d2))
        Sh = 1 / (1 / E + 0.35**2 / M)
        return np.concatenate([Sh.real, Sh.imag])

    x0 = np.r_[p[:6] * 1.3, 0.03, 0.03]
    sig = np.r_[std, std] / np.sqrt(2)

    def baseline():
        try:
            popt, _ = curve_fit(user_model, np.r_[w, w], np.r_[H.real, H.imag], p0=x0, sigma=sig, maxfev=20000,
                                bounds=(0, np.inf))
            return popt
        except RuntimeError:
            return np.full(8, np.nan)

    t_base, popt = median_time(baseline, repeat)
    truth = np.r_[p[:6], p[7:]]
    cost = lambda q: float(np.sum(((user_model(np.r_[w, w], *q) - np.r_[H.real, H.imag]) / sig) ** 2))
    print("1. servo-reflex arm, both delays, 200 bins")
    print(f"   strongarm fit:   {t_ours:8.3f} s  chi2 {cost(ours):9.4g}  d1 {ours[6]*1e3:6.2f} ms  d2 {ours[7]*1e3:6.2f} ms"
          f"  max rel err {np.max(np.abs(ours / truth - 1)):.3g}")
    print(f"   + profile check: {t_prof:8.3f} s  (the default, profile='auto': the same fit, its intervals checked)")
    print(f"   curve_fit (user): {t_base:8.3f} s  chi2 {cost(popt):9.4g}  d1 {popt[6]*1e3:6.2f} ms  d2 {popt[7]*1e3:6.2f} ms"
          f"  max rel err {np.max(np.abs(popt / truth - 1)):.3g}")
    print(f"   ratio baseline/ours: {t_base / t_ours:.2f}  (chi2 of the truth: {cost(truth):.4g})")


def tf_case(repeat):
    from scipy.optimize import curve_fit
    from scipy.signal import lsim

    from strongarm.identify.data import TimeData
    from strongarm.identify.fit import fit
    from strongarm.identify.models import make_model
    from strongarm.identify.order import tf_roots
    from strongarm.identify.spectra import frf_from_time

    dt, T, tau = 1e-3, 60.0, 0.02
    num = [4e4, 8e5]
    den = np.polymul([1, 4, 100], [1, 30, 900])
    t = np.arange(0, T, dt)
    rng = np.random.default_rng(0)
    u = rng.standard_normal(t.size)
    k = int(round(tau / dt))
    ud = np.r_[np.zeros(k), u[:-k]]
    _, y, _ = lsim((num, den), ud, t)
    y = y + 0.05 * np.std(y) * rng.standard_normal(t.size)
    data = TimeData(t, {"u": u, "y": y}, "bench")
    true_poles = np.sort_complex(np.roots(den))

    def ours(profile="never"):  # Jacobian intervals; the time-domain fit replaces them (as the CLI does)
        f = frf_from_time(data, "u", "y", nperseg=4096)
        f = f.subset((f.coherence > 0.5) & (f.w < 2 * np.pi * 100))
        return fit(make_model("tf:1/4", f, delay=True), f, profile=profile), f

    t_ours, (r, f) = median_time(ours, repeat)
    _, poles = tf_roots(r)
    err_ours = np.max(np.abs(np.sort_complex(poles) - true_poles) / np.abs(true_poles))

    def ours_time():  # the spectral fit, then the time-domain output-error refinement on the 60 000 samples
        from strongarm.identify.timefit import LtiPredictor, refine

        r0, _ = ours()
        return refine(r0, LtiPredictor(r0.model_obj, data, "u", "y"))

    t_time, rt = median_time(ours_time, repeat)
    t_sprof, _ = median_time(lambda: ours("auto"), repeat)
    _, poles_t = tf_roots(rt)
    err_time = np.max(np.abs(np.sort_complex(poles_t) - true_poles) / np.abs(true_poles))

    def user_model(ww, b0, b1, a1, a2, a3, a4, d):
        s = 1j * ww[: ww.size // 2]
        G = (b0 * s + b1) / (s**4 + a1 * s**3 + a2 * s**2 + a3 * s + a4) * np.exp(-s * d)
        return np.concatenate([G.real, G.imag])

    def baseline():
        fw = frf_from_time(data, "u", "y", nperseg=4096)
        fw = fw.subset((fw.coherence > 0.5) & (fw.w < 2 * np.pi * 100))
        try:
            popt, _ = curve_fit(user_model, np.r_[fw.w, fw.w], np.r_[fw.H.real, fw.H.imag],
                                p0=[1, 1, 1, 1, 1, 1, 0.01], maxfev=20000)
            return popt
        except RuntimeError:
            return np.full(7, np.nan)

    t_base, popt = median_time(baseline, repeat)
    bp = np.sort_complex(np.roots(np.r_[1.0, popt[2:6]])) if np.all(np.isfinite(popt)) else np.full(4, np.nan)
    err_base = np.max(np.abs(bp - true_poles) / np.abs(true_poles)) if bp.size == 4 else np.nan
    print("2. 60 s at 1 kHz -> tf:1/4 with delay (Welch H1 + fit)")
    print(f"   strongarm:       {t_ours:8.3f} s  delay {r.parameters['delay'].value*1e3:6.2f} ms  max pole rel err "
          f"{err_ours:.3g}  ({f.n_bins} bins)")
    print(f"   + profile check: {t_sprof:8.3f} s  (the spectral fit with the default profile='auto')")
    print(f"   + time domain:   {t_time:8.3f} s  delay {rt.parameters['delay'].value*1e3:6.2f} ms  max pole rel err "
          f"{err_time:.3g}  (output-error on {rt.n_samples} samples, from the spectral fit)")
    print(f"   curve_fit (user): {t_base:8.3f} s  delay {popt[6]*1e3:6.2f} ms  max pole rel err {err_base:.3g}")
    print(f"   ratio baseline/ours: {t_base / t_ours:.2f} (spectral), {t_base / t_time:.2f} (with the time domain)")


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=5)
    a = ap.parse_args()
    import os

    print("load average (1, 5, 15 min):", " ".join(f"{x:.2f}" for x in os.getloadavg()))
    servo_case(a.repeat)
    tf_case(a.repeat)


if __name__ == "__main__":
    main()
