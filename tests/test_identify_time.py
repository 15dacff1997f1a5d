"""Identification in the time domain (issue 9): exact discretisation, round trips from time series, coverage.

Time series come from strongarm's own simulator (closed loop, the config predictor) or, for the
open-loop tf: path, from scipy's lsim on a 50 times finer grid with the delayed input interpolated
linearly (an independent evaluation of the first-order hold with a fractional delay).  The G_d
model (Part II App. A's load path) is round-tripped on frequency data evaluated in the test.
"""

import numpy as np
import pytest
from scipy.linalg import expm
from scipy.signal import butter, lsim, sosfilt

from strongarm.identify.data import FrequencyData, TimeData
from strongarm.identify.fit import fit
from strongarm.identify.models import make_model
from strongarm.identify.spectra import frf_from_time
from strongarm.identify.timefit import (ConfigPredictor, LtiPredictor, _piece, foh_delay_response,
                                       foh_delay_sensitivities, refine)


def values(r):
    return np.array([p.value for p in r.parameters.values()])


def lsim_foh_delayed(num, den, delay, u, dt, up=10):
    """y at the samples of num/den e^{-s delay} u, u linear between samples and 0 before the first one
    (the fine grid, dt / up, holds every breakpoint of the delayed input for the delays used here)."""
    t = np.arange(u.size) * dt
    tf = np.arange(0, t[-1] + dt / up / 2, dt / up)
    ud = np.interp(tf - delay, np.r_[-dt, t], np.r_[0.0, u], left=0.0)
    _, y, _ = lsim((num, den), ud, tf)
    return y[::up]


# ----------------------------------------------------------------- exact discretisation
def test_piece_matches_the_matrix_exponential():
    for lam in (-0.3 + 0j, -30 + 80j, -1e-7 + 0j, 2.0 - 1j, -900.0 + 0j):
        for h in (1e-3, 0.37e-3, 0.0):
            M = expm(np.array([[lam * h, h, 0], [0, 0, 1], [0, 0, 0]], complex))
            got = _piece(lam, h)
            want = (M[0, 0], M[0, 1] - M[0, 2], M[0, 2])
            np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-18)


@pytest.mark.parametrize("delay", [0.0, 0.02, 0.0203, 0.0005])
def test_foh_with_fractional_delay_matches_lsim(delay):
    dt = 1e-3
    u = np.random.default_rng(0).standard_normal(3000)
    num, den = [4e4, 8e5], np.polymul([1, 4, 100], [1, 30, 900])
    want = lsim_foh_delayed(num, den, delay, u, dt)
    got = foh_delay_response(num, den, delay, u, dt)
    assert np.max(np.abs(got - want)) < 1e-10 * np.max(np.abs(want))


def test_zoh_matches_the_zoh_discretisation():
    from scipy.signal import cont2discrete, dlsim

    dt, k = 1e-3, 20
    u = np.random.default_rng(1).standard_normal(2000)
    num, den = [2.0, 30.0], [1.0, 3.0, 50.0]
    nd, dd, _ = cont2discrete((num, den), dt, method="zoh")
    _, want = dlsim((nd.ravel(), dd, dt), np.r_[np.zeros(k), u[:-k]])
    got = foh_delay_response(num, den, k * dt, u, dt, hold="zoh")
    assert np.max(np.abs(got - want.ravel())) < 1e-8 * np.max(np.abs(want))


@pytest.mark.parametrize("num, den, delay, hold", [
    ([4e4, 8e5], np.polymul([1, 4, 100], [1, 30, 900]), 0.0203, "foh"),  # complex pairs, fractional delay
    ([2.0, 3.0, 30.0], [1.0, 3.0, 50.0], 0.0105, "foh"),                 # biproper
    ([0.0, 20.0], [1.0, 8.0], 0.0237, "foh"),                            # a zero leading coefficient, real pole
    ([2.0, 30.0], np.polymul([1.0, 3.0, 50.0], [1.0, 7.0]), 0.0207, "zoh"),
])
def test_sensitivities_match_central_differences_of_the_response(num, den, delay, hold):
    """The analytic Jacobian of the exact discretisation (the time-domain fit's) against central
    differences of foh_delay_response itself, column by column (numerator, den[1:], delay)."""
    dt = 1e-3
    u = np.random.default_rng(0).standard_normal(3000)
    y, J = foh_delay_sensitivities(num, den, delay, u, dt, hold)
    np.testing.assert_allclose(y, foh_delay_response(num, den, delay, u, dt, hold), rtol=0, atol=1e-12 * np.abs(y).max())
    q = np.r_[num, np.asarray(den, float)[1:], delay]
    nb = len(num)
    assert J.shape == (u.size, q.size)
    for k in range(q.size):
        h = 1e-6 * max(abs(q[k]), 1e-3) if k < q.size - 1 else 1e-7
        cols = []
        for sgn in (1, -1):
            qq = q.copy()
            qq[k] += sgn * h
            cols.append(foh_delay_response(qq[:nb], np.r_[1.0, qq[nb:-1]], qq[-1], u, dt, hold))
        fd = (cols[0] - cols[1]) / (2 * h)
        assert np.max(np.abs(fd - J[:, k])) < 1e-6 * np.max(np.abs(J[:, k])), k


def test_tf_time_fit_uses_the_sensitivities_not_differences(monkeypatch):
    """The tf: refinement simulates about once per evaluation: each Jacobian is one call of the
    sensitivities, not one simulation per parameter (7 here)."""
    data, truth = _tf_record(0.0237, 0.0, np.random.default_rng(3))
    f = frf_from_time(data, "u", "y", nperseg=1024)
    f = f.subset(f.w < 2 * np.pi * 50)
    r = fit(make_model("tf:1/3", f, delay=True), f, profile="never")  # refine replaces its intervals
    calls = {"predict": 0, "sens": 0}
    pred = LtiPredictor(r.model_obj, data, "u", "y")
    p0, s0 = pred.predict, pred.sensitivities
    monkeypatch.setattr(pred, "predict", lambda p: calls.__setitem__("predict", calls["predict"] + 1) or p0(p))
    monkeypatch.setattr(pred, "sensitivities", lambda p: calls.__setitem__("sens", calls["sens"] + 1) or s0(p))
    rr = refine(r, pred, n_starts=4)
    np.testing.assert_allclose(values(rr), truth, rtol=1e-6)
    assert calls["sens"] >= 1
    # the evaluations of each run (at most about two per Jacobian) and 12 candidate starts' costs
    assert calls["predict"] <= 2 * calls["sens"] + 12 + 4, calls


# ----------------------------------------------------------------- open loop, tf: with delay
def _tf_record(delay, noise, rng, T=8.0, dt=1e-3):
    num, den = [50.0, 100.0], np.polymul([1, 1], [1, 4, 100])
    u = rng.standard_normal(int(round(T / dt)))
    y = lsim_foh_delayed(num, den, delay, u, dt)
    y = y + noise * np.std(y) * rng.standard_normal(y.size)
    return TimeData(np.arange(u.size) * dt, {"u": u, "y": y}, "lsim"), np.r_[num, den[1:], delay]


def test_tf_with_delay_from_a_time_series_round_trips_noise_free():
    data, truth = _tf_record(0.0237, 0.0, np.random.default_rng(3))
    f = frf_from_time(data, "u", "y", nperseg=1024)
    f = f.subset(f.w < 2 * np.pi * 50)
    r = fit(make_model("tf:1/3", f, delay=True), f, profile="never")
    assert np.max(np.abs(values(r) / truth - 1)) > 1e-4  # the Welch estimate alone: leakage
    rr = refine(r, LtiPredictor(r.model_obj, data, "u", "y"), n_starts=4)
    np.testing.assert_allclose(values(rr), truth, rtol=1e-6)
    assert rr.residual == "time" and rr.n_samples == data.n_samples
    assert any("rounding error" in n for n in rr.notes)


def test_the_time_fit_drops_the_spectral_fits_interval_notes():
    """The time-domain fit replaces the spectral fit's intervals: the notes that described those
    (profile likelihood, one-sided ends, the profile's own) and its profile go with them."""
    rng = np.random.default_rng(4)
    dt = 1e-3
    u = rng.standard_normal(4000)
    y = lsim_foh_delayed([20.0], [1.0, 10.0], 0.015, u, dt)
    y = y + 0.05 * np.std(y) * rng.standard_normal(y.size)
    data = TimeData(np.arange(u.size) * dt, {"u": u, "y": y}, "lsim")
    f = frf_from_time(data, "u", "y", nperseg=512)
    f = f.subset(f.w < 2 * np.pi * 50)
    r = fit(make_model("tf:0/1", f, delay=True), f, profile="always")
    assert r.profile is not None and any(n.startswith("intervals: profile likelihood") for n in r.notes)
    rr = refine(r, LtiPredictor(r.model_obj, data, "u", "y"))
    assert rr.profile is None
    assert not any(n.startswith(("intervals: profile", "one-sided interval: ")) or n in r.profile.notes
                   for n in rr.notes), rr.notes
    assert any(n.startswith("time-domain output-error fit") for n in rr.notes)


def test_time_domain_intervals_cover_the_truth():
    """100 seeds (each a 3 s record at 1 kHz of 20/(s + 8) e^{-0.0237 s} u, white input, 10 % white
    output noise): the time-domain 95 % intervals of num[0], den[1] and the delay cover the truth in
    88-99 % of the seeds.  100 seeds, not 200 (each refinement costs a few hundred simulations on a
    loaded machine); the binomial spread at 100 is +-2.2 %, hence the lower bound 88 %."""
    rng = np.random.default_rng(20261217)
    num, den, delay, dt = [20.0], [1.0, 8.0], 0.0237, 1e-3
    truth = np.array([20.0, 8.0, delay])
    n = 100
    hits = np.zeros(3)
    for _ in range(n):
        u = rng.standard_normal(3000)
        y = lsim_foh_delayed(num, den, delay, u, dt)
        y = y + 0.1 * np.std(y) * rng.standard_normal(y.size)
        data = TimeData(np.arange(u.size) * dt, {"u": u, "y": y}, "lsim")
        f = frf_from_time(data, "u", "y", nperseg=256)
        f = f.subset(f.w < 2 * np.pi * 50)
        r = fit(make_model("tf:0/1", f, delay=True), f, n_starts=1, profile="never")
        rr = refine(r, LtiPredictor(r.model_obj, data, "u", "y"))
        hits += [lo <= t <= hi for (lo, hi), t in zip((p.ci95 for p in rr.parameters.values()), truth)]
    cover = hits / n
    assert np.all((cover >= 0.88) & (cover <= 0.99)), cover


def test_open_loop_time_fit_refuses_an_improper_tf():
    from strongarm.errors import InputError

    data, _ = _tf_record(0.0, 0.0, np.random.default_rng(0), T=1.0)
    f = frf_from_time(data, "u", "y", nperseg=256)
    with pytest.raises(InputError, match="improper"):
        LtiPredictor(make_model("tf:3/2", f), data, "u", "y")


# ----------------------------------------------------------------- closed loop, strongarm's simulator
def _sim_record(cfg, T, amp, fc, seed=0):
    from strongarm.sim.engine import simulate
    from strongarm.sim.inputs import Signal
    from strongarm.sim.run import config_model

    dt = 1e-3
    t = np.arange(0, T + dt / 2, dt)
    r = amp * sosfilt(butter(4, 2 * fc * dt, output="sos"), np.random.default_rng(seed).standard_normal(t.size))
    res = simulate(config_model(cfg, None), Signal("csv", {}, (t, 0 * t)), Signal("csv", {}, (t, r)),
                   duration=T, dt=dt, initial="rest")
    return TimeData(res.t, {"r": r, "y_e": res.signals["y_e"], "f_eh": res.signals["f_eh"]}, "sim")


def test_impedance_from_the_simulator_round_trips_to_1e6():
    """Part I's extender with S_h = 0.143 s^2 + s + 3 (a passive person pushed by a random load), 10 s of
    the simulator's y_e, f_eh: the Welch fit is off by about 1 %, the time-domain fit returns I, B, K to 1e-6."""
    from strongarm.config import load_example

    cfg = load_example("kazerooni1990", sets=["human.S_h.num[2]=3.0"])
    data = _sim_record(cfg, 10.0, 5.0, 30.0)
    f = frf_from_time(data, "y_e", "f_eh", nperseg=2048, sign=-1)
    f = f.subset((f.coherence > 0.5) & (f.w < 2 * np.pi * 15))
    r = fit(make_model("human.impedance", f), f, profile="never")
    truth = np.array([0.143, 1.0, 3.0])
    assert np.max(np.abs(values(r) / truth - 1)) > 1e-3
    rr = refine(r, ConfigPredictor(r.model_obj, cfg, data, load="r"))
    np.testing.assert_allclose(values(rr), truth, rtol=1e-6)


def _multisine_record(cfg, period, n_periods, n_lines, amp=5.0, seed=0):
    """The simulator's y_e, f_eh (from equilibrium, a passive person) under a periodic multisine load r:
    lines 1..n_lines of the period (``period`` samples of 1 ms), random phases, RMS ``amp``."""
    from strongarm.sim.engine import simulate
    from strongarm.sim.inputs import Signal
    from strongarm.sim.run import config_model

    dt = 1e-3
    T = period * n_periods * dt
    t = np.arange(period * n_periods + 1) * dt
    k = np.arange(1, n_lines + 1)
    ph = np.random.default_rng(seed).uniform(0, 2 * np.pi, n_lines)
    r = np.cos(2 * np.pi * k[:, None] * t[None, :] / (period * dt) + ph[:, None]).sum(axis=0)
    r *= amp / np.std(r)
    res = simulate(config_model(cfg, None), Signal("csv", {}, (t, 0 * t)), Signal("csv", {}, (t, r)),
                   duration=T, dt=dt, initial="equilibrium")
    return TimeData(res.t, {"r": r, "y_e": res.signals["y_e"], "f_eh": res.signals["f_eh"]}, "sim")


def test_servo_reflex_arm_from_the_simulator_round_trips_to_1e6():
    """Gadi et al.'s servo-reflex arm (their parameters, d1 = 25.3 ms, d2 = 49.7 ms) on the device of
    gadi2013.toml, pushed by a periodic multisine (60 lines of a 2.048 s period, 6 periods): the
    spectral fit to the leakage-free estimate of the last 3 periods (one period per segment, no window)
    is off by about 1 % (the RK4 recording is not the continuous model), and the time-domain fit
    returns every parameter, both delays included, to 1e-6.  The position reflex K Gp e^{-s d1} is
    nearly absorbed by J, B, K here (a weak direction about 1e-7 of the strongest): the fit needs the
    central-difference Jacobian and the dogbox steps (the reflective trust region crawled)."""
    from strongarm.config import load_example

    d1, d2 = 0.0253, 0.0497
    cfg = load_example("gadi2013", sets=[f"human.d1={d1}", f"human.d2={d2}"])
    P = 2048
    data = _multisine_record(cfg, P, 6, 60)
    tail = TimeData(data.t[3 * P:], {c: data.column(c, c)[3 * P:] for c in ("r", "y_e", "f_eh")}, "sim")
    f = frf_from_time(tail, "y_e", "f_eh", nperseg=P, noverlap=0, window="boxcar", sign=-1)
    line = f.w / (2 * np.pi / (P * data.dt))
    f = f.subset((np.abs(line - np.round(line)) < 1e-6) & (np.round(line) >= 1) & (np.round(line) <= 60))
    assert f.n_bins == 60
    r = fit(make_model("human.servo_reflex", f), f, fixed={"la": 0.35}, profile="never")
    truth = np.array([0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, d1, d2])
    assert np.max(np.abs(values(r) / truth - 1)) > 1e-3
    pred = ConfigPredictor(r.model_obj, cfg, data, load="r", initial="equilibrium")
    sims = []
    predict = pred.predict
    pred.predict = lambda p: sims.append(1) or predict(p)
    rr = refine(r, pred)
    np.testing.assert_allclose(values(rr), truth, rtol=1e-6)
    assert any("rounding error" in n for n in rr.notes)
    # a converging fit, not a crawl: a few dozen steps of 8 parameters (forward differences and
    # reflective steps took about 6000 simulations to get there)
    assert len(sims) < 1000, len(sims)


def test_a_stiff_candidate_is_refused_before_the_simulator_allocates_it():
    """A candidate arm with a tiny inertia (fastest mode about 1e11 rad/s) would make the simulator
    sub-step 2e8 times per 1 ms sample and allocate terabytes (a MemoryError, or the process killed,
    in the middle of a fit): the predictor refuses it with a ModelError, which the fit treats as a
    refused candidate."""
    from strongarm.config import load_example
    from strongarm.errors import ModelError

    cfg = load_example("gadi2013", sets=["human.d1=0.025", "human.d2=0.05"])
    data = _sim_record(cfg, 1.0, 5.0, 20.0)
    pred = ConfigPredictor(make_model("human.servo_reflex"), cfg, data, load="r")
    p = np.array([0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.025, 0.05])
    np.testing.assert_allclose(pred.predict(p)["f_eh"], data.column("f_eh", "f_eh"), rtol=0, atol=1e-12)
    p[0] = 1e-20
    with pytest.raises(ModelError, match="sub-steps"):
        pred.predict(p)


def test_the_delays_the_config_fit_may_take_are_simulated_accurately():
    """Every delay the config predictor lets the fit take (>= its floor) is simulated at the recording's
    step as accurately as a longer one: against the same run at a quarter of the step, the position reflex
    delay at the floor (one step) and between steps is within 1e-6 of the peak (before the simulator's
    fix of short delays it was 10 % off at 1 ms and 3e-3 at 2.5 ms with a 1 ms step)."""
    from strongarm.config import load_example
    from strongarm.sim.engine import simulate
    from strongarm.sim.inputs import Signal
    from strongarm.sim.run import config_model

    cfg0 = load_example("gadi2013")
    data = _sim_record(cfg0, 1.0, 5.0, 5.0)
    floor = ConfigPredictor(make_model("human.servo_reflex"), cfg0, data, load="r").delay_floor
    assert floor >= data.dt
    assert floor == data.dt
    for d1 in (floor, floor + 0.4 * data.dt, 2.5 * data.dt):
        cfg = load_example("gadi2013", sets=[f"human.d1={d1!r}", "human.d2=0.05"])
        t = np.arange(0, 3.0 + 1e-5, 1e-4)
        r = 5.0 * sosfilt(butter(4, 2 * 5 * 1e-4, output="sos"), np.random.default_rng(0).standard_normal(t.size))
        runs = [simulate(config_model(cfg, None), Signal("csv", {}, (t, 0 * t)), Signal("csv", {}, (t, r)),
                         duration=3.0, dt=dt, initial="equilibrium").signals["f_eh"][::k]
                for dt, k in ((1e-3, 1), (2.5e-4, 4))]
        assert np.max(np.abs(runs[0] - runs[1])) < 1e-6 * np.max(np.abs(runs[1])), d1


# ----------------------------------------------------------------- G_d (Part II App. A)
def gd_actuator(K, tau, wn, z, w):
    s = 1j * w
    return K * (tau * s + 1) / (s**2 / wn**2 + 2 * z * s / wn + 1)


def test_actuator_G_d_round_trip_and_config(part2):
    """G_d of Part II's actuator evaluated here from its constants: fitted back to Kp_over_Dm2, tau_d,
    omega_e, zeta_e to 1e-6, and --into writes V_t so that the config's G_d is the fitted one."""
    from strongarm.identify.writeconfig import fitted_raw
    from strongarm.config import validate
    from strongarm.models.extender import HydraulicActuator

    a = part2.model.extender.actuator
    tau = a.V_t / (4 * a.beta_e * a.Kp_over_Dm2 * a.D_m**2)
    truth = np.array([a.Kp_over_Dm2, tau, a.omega_e, a.zeta_e])
    w = np.logspace(-0.5, 2.5, 80)
    d = FrequencyData(w, gd_actuator(*truth, w))
    r = fit(make_model("actuator.G_d"), d)
    np.testing.assert_allclose(values(r), truth, rtol=1e-6)
    # a config with a different G_d gets the fitted one back
    raw = dict(part2.raw)
    raw["extender"] = {**raw["extender"], "actuator": {**raw["extender"]["actuator"], "V_t": a.V_t * 3,
                                                      "omega_e": 40.0}}
    new = validate(fitted_raw(r, raw)).extender.actuator
    act = HydraulicActuator.fitted(**new.model_dump(exclude={"form"}))
    np.testing.assert_allclose(act.G_d().freqresp(w), d.H, rtol=1e-6)
    assert new.Kq_over_Dm == a.Kq_over_Dm
