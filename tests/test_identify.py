"""Identification: round trips, interval coverage, delays, closed-loop bias, order selection, App. A.

Frequency data are evaluated here independently of the identify models (closed forms
written out in the test, or the project's block models where the identify model is a
closed form); time series come from strongarm's own simulator.
"""

import numpy as np
import pytest
from scipy.signal import csd, welch

from strongarm.errors import InputError, StrongarmError
from strongarm.identify.data import FrequencyData, TimeData
from strongarm.identify.fit import fit
from strongarm.identify.models import check_reference, make_model, servo_reflex_response
from strongarm.identify.spectra import frf_from_time, segment_spectra


def _noise(rng, std, n):
    return std / np.sqrt(2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


# ----------------------------------------------------------------- independent evaluations
def sh_impedance(p, w, d=0.0):
    s = 1j * w
    return (p[0] * s**2 + p[1] * s + p[2]) * np.exp(-s * d)


def sh_flesh_muscle(I1, g, ph, k, w):
    s = 1j * w
    return 1.0 / (1.0 / I1 + 1.0 / (g * s**2 + ph * s + k))


def gp_actuator(K, wn, z, w):
    s = 1j * w
    return K / (s**2 / wn**2 + 2 * z * s / wn + 1)


def sh_servo_block(p, w):
    """S_h from the project's block model (the diagram of Gadi et al. eqs 3-7)."""
    from strongarm.models.human import servo_reflex

    h = servo_reflex(*p)
    return h.S_h.freqresp(w, h.delays)


def values(r, names):
    return np.array([r.parameters[n].value for n in names])


# ----------------------------------------------------------------- round trips, noise-free
@pytest.mark.parametrize("name,p,H,fixed,names", [
    ("human.impedance", [0.143, 1.0, 3.0], lambda w: sh_impedance([0.143, 1.0, 3.0], w), {}, ["I", "B", "K"]),
    ("human.flesh_muscle", [200.0, 0.36, 1.5, 2.0], lambda w: sh_flesh_muscle(200.0, 0.36, 1.5, 2.0, w), {},
     ["I_m1", "gamma", "phi", "kappa"]),
    ("actuator", [533.7, 27.0, 0.45], lambda w: gp_actuator(533.7, 27.0, 0.45, w), {},
     ["Kq_over_Dm", "omega_e", "zeta_e"]),
])
def test_round_trip_noise_free(name, p, H, fixed, names):
    w = np.logspace(-0.5, 2, 80)
    d = FrequencyData(w, H(w))
    r = fit(make_model(name, d), d, fixed=fixed)
    np.testing.assert_allclose(values(r, names), p, rtol=1e-6)
    assert r.vaf_pct > 99.9999


def test_round_trip_impedance_with_delay():
    w = np.logspace(-0.5, 2, 80)
    d = FrequencyData(w, sh_impedance([0.143, 1.0, 3.0], w, 0.03))
    r = fit(make_model("human.impedance", d, delay=True), d)
    np.testing.assert_allclose(values(r, ["I", "B", "K", "delay"]), [0.143, 1.0, 3.0, 0.03], rtol=1e-6)
    assert r.delay_s == pytest.approx({"delay": 0.03}, rel=1e-6)


def test_round_trip_servo_reflex_both_delays():
    p = [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.025, 0.05]
    w = np.logspace(-1, 2, 200)
    d = FrequencyData(w, sh_servo_block(p, w))
    r = fit(make_model("human.servo_reflex"), d, fixed={"la": 0.35})
    np.testing.assert_allclose(values(r, ["J", "B", "K", "Gp", "Gv", "E", "la", "d1", "d2"]), p, rtol=1e-6)
    assert r.parameters["la"].fixed


def test_servo_reflex_closed_form_equals_the_block_model():
    rng = np.random.default_rng(3)
    w = np.logspace(-1, 2.5, 50)
    for _ in range(10):
        p = [rng.uniform(0.02, 0.3), rng.uniform(0, 3), rng.uniform(0, 10), rng.uniform(0, 5), rng.uniform(0, 1),
             rng.uniform(200, 3000), rng.uniform(0.2, 0.5), rng.uniform(0, 0.1), rng.uniform(0, 0.1)]
        a, b = servo_reflex_response(p, w), sh_servo_block(p, w)
        np.testing.assert_allclose(a, b, rtol=1e-10)
        check_reference(make_model("human.servo_reflex"), np.array(p), w)


def test_servo_reflex_requires_the_arm_length():
    w = np.logspace(-1, 2, 50)
    d = FrequencyData(w, servo_reflex_response([0.1, 0.89, 4, 2, 0.3, 920, 0.35, 0.02, 0.05], w))
    with pytest.raises(InputError, match="la.*cannot be identified"):
        fit(make_model("human.servo_reflex"), d)


def test_analytic_jacobians_match_finite_differences():
    w = np.logspace(-1, 2, 30)
    cases = [("human.impedance", [0.1, 1.0, 3.0, 0.02], True), ("human.flesh_muscle", [200, 0.36, 1.5, 2.0], False),
             ("human.servo_reflex", [0.1, 0.89, 4, 2, 0.3, 920, 0.35, 0.025, 0.05], False),
             ("actuator", [533.7, 27.0, 0.45], False)]
    for name, p, delay in cases:
        m = make_model(name, delay=delay)
        p = np.array(p, float)
        J = m.jacobian(p, w)
        for i in range(p.size):
            h = 1e-6 * max(abs(p[i]), 1e-3)
            e = np.zeros_like(p)
            e[i] = h
            fd = (m.response(p + e, w) - m.response(p - e, w)) / (2 * h)
            np.testing.assert_allclose(J[:, i], fd, rtol=1e-5, atol=1e-7 * np.abs(fd).max(), err_msg=f"{name} {i}")


def test_tf_with_delay_round_trip():
    # G = 50 (s + 2) / ((s + 1)(s^2 + 4 s + 100)) e^{-0.04 s}
    w = np.logspace(-1, 2, 120)
    s = 1j * w
    H = 50 * (s + 2) / ((s + 1) * (s**2 + 4 * s + 100)) * np.exp(-0.04 * s)
    d = FrequencyData(w, H)
    r = fit(make_model("tf:1/3", d, delay=True), d)
    num = [r.parameters["num[0]"].value, r.parameters["num[1]"].value]
    den = [1.0] + [r.parameters[f"den[{i}]"].value for i in (1, 2, 3)]
    np.testing.assert_allclose(num, [50, 100], rtol=1e-6)
    np.testing.assert_allclose(den, np.polymul([1, 1], [1, 4, 100]), rtol=1e-6)
    assert r.parameters["delay"].value == pytest.approx(0.04, rel=1e-6)
    assert r.order == (1, 3)


def test_primary_loop_round_trip(part2):
    from strongarm.models import extender as X

    act = X.HydraulicActuator.fitted(**part2.model.extender.actuator.model_dump(exclude={"form"}))
    ext = X.velocity_loop(act, **part2.model.extender.loop.model_dump())
    w = np.logspace(0, 2.3, 60)
    d = FrequencyData(w, ext.G_e[0, 0].freqresp(w))
    m = make_model("primary_loop", cfg=part2)
    r = fit(m, d, starts=[np.array([300.0, 40.0, 0.7])])
    np.testing.assert_allclose(values(r, ["Kq_over_Dm", "omega_e", "zeta_e"]), [533.7, 27.0, 0.45], rtol=1e-6)


# ----------------------------------------------------------------- noisy: interval coverage
def test_intervals_cover_the_truth_90_to_99_percent():
    """200 seeds, complex Gaussian noise of known std (5 % of |S_h|): every free parameter's 95 %
    interval covers its true value in 90-99 % of the seeds (both the log-space and the linear
    intervals are exercised)."""
    p = np.array([200.0, 0.36, 1.5, 4.0])
    names = ["I_m1", "gamma", "phi", "kappa"]
    w = np.logspace(-0.3, 2, 40)
    H0 = sh_flesh_muscle(*p, w)
    std = 0.05 * np.abs(H0)
    m = make_model("human.flesh_muscle")
    rng = np.random.default_rng(20261217)
    hits = np.zeros(len(names))
    n = 200
    for _ in range(n):
        d = FrequencyData(w, H0 + _noise(rng, std, w.size), std=std)
        r = fit(m, d, n_starts=1)
        for k, name in enumerate(names):
            lo, hi = r.parameters[name].ci95
            hits[k] += lo <= p[k] <= hi
    cover = hits / n
    assert np.all((cover >= 0.90) & (cover <= 0.99)), dict(zip(names, cover))


def test_scaled_intervals_cover_with_unknown_noise():
    """Without a std column the covariance is scaled by the residual variance (Student t): coverage still 90-99 %."""
    p = np.array([0.143, 1.0, 3.0])
    w = np.logspace(-0.5, 1.5, 30)
    H0 = sh_impedance(p, w)
    rng = np.random.default_rng(7)
    m = make_model("human.impedance")
    hits = np.zeros(3)
    n = 200
    for _ in range(n):
        H = H0 * (1 + _noise(rng, 0.03, w.size))
        r = fit(m, FrequencyData(w, H), n_starts=1)
        assert r.sigma == "scaled"
        for k, name in enumerate(["I", "B", "K"]):
            lo, hi = r.parameters[name].ci95
            hits[k] += lo <= p[k] <= hi
    assert np.all((hits / n >= 0.90) & (hits / n <= 0.99)), hits / n


# ----------------------------------------------------------------- delays told apart
def test_reflex_delays_of_25_and_50_ms_are_told_apart():
    """Servo-reflex arm with d1 = d2 = 25 ms and with 50 ms, complex noise of 1 % of |S_h| per bin
    (the error of an H1 estimate with coherence 0.98 averaged over 25 segments), 200 bins
    0.1-100 rad/s: the two fitted velocity-reflex delays d2 are within 10 % of their truth and have
    disjoint 95 % intervals.  (The position-reflex delay d1 is not resolved at this noise: the fit
    puts Gp on its bound 0, where K Gp e^{-s d1} vanishes and K takes its part; it says so in its
    notes, and the intervals of that biased basin need not cover the truth.)  The intervals here are
    the Jacobian ones (profile="never"): the profile of this 8-parameter, many-minima fit costs about
    a minute (its d2 intervals are disjoint too); the profile is tested in test_identify_profile.py."""
    w = np.logspace(-1, 2, 200)
    rng = np.random.default_rng(11)
    cis = []
    for d in (0.025, 0.05):
        p = [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, d, d]
        H0 = servo_reflex_response(p, w)
        std = 0.01 * np.abs(H0)
        r = fit(make_model("human.servo_reflex"), FrequencyData(w, H0 + _noise(rng, std, w.size), std=std),
                fixed={"la": 0.35}, profile="never")
        lo, hi = r.parameters["d2"].ci95
        assert r.parameters["d2"].value == pytest.approx(d, rel=0.1)
        assert any("bound" in n for n in r.notes) or lo <= d <= hi
        cis.append((lo, hi))
    assert cis[0][1] < cis[1][0]


# ----------------------------------------------------------------- spectra
def test_welch_segments_agree_with_scipy_csd():
    rng = np.random.default_rng(1)
    x = rng.standard_normal(8192)
    y = np.convolve(x, [0.5, 0.3, 0.1], mode="same") + 0.1 * rng.standard_normal(8192)
    seg = segment_spectra(x, y, 1e-3, 512)
    H, coh, std = seg.estimate()
    f, Pxy = csd(x, y, fs=1000.0, nperseg=512)
    _, Pxx = welch(x, fs=1000.0, nperseg=512)
    np.testing.assert_allclose(H, (Pxy / Pxx)[1:], rtol=1e-10)
    _, Cxy = __import__("scipy.signal", fromlist=["coherence"]).coherence(x, y, fs=1000.0, nperseg=512)
    np.testing.assert_allclose(coh, Cxy[1:], rtol=1e-8, atol=1e-12)


def _closed_loop_record(rng, P=2048, reps=64, dt=1e-3, uh_amp=1.0, r_amp=3.0):
    """A person (flesh-muscle S_h of Part II) in closed loop with a device of impedance
    Z_d = 0.05 s^2 + 2 s + 20: y = (r + f_eh) / Z_d, f_eh = u_h - S_h y.  The injected force r is a
    random-phase multisine of period P samples (so a boxcar segment of P samples has no leakage),
    u_h the person's own white activity.  Synthesised exactly in the frequency domain."""
    n = P * reps
    w = 2 * np.pi * np.fft.rfftfreq(n, dt)
    s = 1j * w
    Sh = np.zeros_like(s)
    Sh[1:] = sh_flesh_muscle(200.0, 0.36, 1.5, 0.0, w[1:])
    Zd = 0.05 * s**2 + 2 * s + 20.0
    Rp = np.zeros(P // 2 + 1, complex)
    Rp[1:] = np.exp(2j * np.pi * rng.uniform(size=P // 2))
    rp = np.fft.irfft(Rp, P)
    R = np.fft.rfft(np.tile(r_amp * rp / rp.std(), reps))
    U = np.fft.rfft(uh_amp * rng.standard_normal(n))
    Y = (R + U) / (Zd + Sh)
    F = U - Sh * Y
    t = np.arange(n) * dt
    return TimeData(t, {"r": np.fft.irfft(R, n), "y_e": np.fft.irfft(Y, n), "f_eh": np.fft.irfft(F, n)}, "loop")


PERIODIC = dict(nperseg=2048, noverlap=0, window="boxcar", sign=-1)


def test_closed_loop_direct_estimate_is_biased_the_instrumented_one_is_not():
    """The person's own activity moves the device too, so y_e is correlated with the force noise: the
    direct H1 estimate of S_h = -f_eh / y_e is biased toward the device's impedance; the instrumented
    S_rf / S_ry is not (Ludvig & Perreault 2011)."""
    rng = np.random.default_rng(5)
    data = _closed_loop_record(rng)
    band = lambda f: f.subset((f.w > 2) & (f.w < 150))
    direct = band(frf_from_time(data, "y_e", "f_eh", **PERIODIC))
    inst = band(frf_from_time(data, "y_e", "f_eh", instrument="r", **PERIODIC))
    true = sh_flesh_muscle(200.0, 0.36, 1.5, 0.0, direct.w)
    err_direct = np.median(np.abs(direct.H / true - 1))
    err_inst = np.median(np.abs(inst.H / true - 1))
    assert err_direct > 0.1 and err_inst < 0.05 and err_direct > 3 * err_inst, (err_direct, err_inst)
    m = make_model("human.flesh_muscle")
    truth = (("I_m1", 200.0), ("gamma", 0.36), ("phi", 1.5))
    r_inst = fit(m, inst, fixed={"kappa": 0.0})
    for name, v in truth:
        lo, hi = r_inst.parameters[name].ci95
        assert lo <= v <= hi, (name, lo, hi)
    r_dir = fit(m, direct, fixed={"kappa": 0.0})
    missed = [k for k, v in truth if not r_dir.parameters[k].ci95[0] <= v <= r_dir.parameters[k].ci95[1]]
    assert missed, "the direct estimate should miss the truth"


def test_time_series_from_the_simulator_round_trips(part2):
    """Part II with a passive person (u_h = 0) pushed by a random external force: S_h = -f_eh/y_e from the
    simulator's y_e, f_eh (RK4 at 1 ms, 60 s) returns Part II's I_m1, gamma, phi to within 1 %
    (the tolerance is the simulator's step and the Welch estimate's leakage at the resonance,
    not the fit: frequency data round-trip to 1e-6 above)."""
    from scipy.signal import butter, sosfilt

    from strongarm.sim.engine import simulate
    from strongarm.sim.inputs import Signal
    from strongarm.sim.run import config_model

    dt, T = 1e-3, 60.0
    t = np.arange(0, T + dt / 2, dt)
    rng = np.random.default_rng(0)
    r = 5 * sosfilt(butter(4, 2 * 30 * dt, output="sos"), rng.standard_normal(t.size))
    res = simulate(config_model(part2, None), Signal("csv", {}, (t, 0 * t)), Signal("csv", {}, (t, r)),
                   duration=T, dt=dt, initial="rest")
    data = TimeData(res.t, {"y_e": res.signals["y_e"], "f_eh": res.signals["f_eh"]}, "sim")
    f = frf_from_time(data, "y_e", "f_eh", nperseg=4096, sign=-1)
    f = f.subset((f.coherence > 0.5) & (f.w < 2 * np.pi * 20))
    rr = fit(make_model("human.flesh_muscle"), f, fixed={"kappa": 0.0})
    np.testing.assert_allclose(values(rr, ["I_m1", "gamma", "phi"]), [200.0, 0.36, 1.5], rtol=0.01)


# ----------------------------------------------------------------- order selection
def test_order_selection_picks_the_true_order_and_flags_an_overfit():
    from strongarm.identify.order import overfit_reasons, select_order

    w = np.logspace(-1, 2, 100)
    s = 1j * w
    H0 = 20 * (s + 5) / ((s + 1) * (s**2 + 6 * s + 100))
    rng = np.random.default_rng(2)
    d = FrequencyData(w, H0 * (1 + _noise(rng, 0.01, w.size)))
    sel = select_order(d, 4, max_nz=3)
    assert sel.chosen == (1, 3)
    big = sel.fits[(3, 4)]
    assert overfit_reasons(sel, 3, 4, big)
    assert not overfit_reasons(sel, 1, 3, sel.fits[(1, 3)])


# ----------------------------------------------------------------- bootstrap
def test_bootstrap_over_segments_gives_intervals_around_the_estimate():
    from strongarm.identify.bootstrap import apply_bootstrap, bootstrap

    rng = np.random.default_rng(9)
    data = _closed_loop_record(rng, P=1024, reps=32, uh_amp=0.3)
    f = frf_from_time(data, "y_e", "f_eh", instrument="r", **{**PERIODIC, "nperseg": 1024})
    f = f.subset((f.w > 2) & (f.w < 150))
    r = fit(make_model("human.flesh_muscle"), f, fixed={"kappa": 0.0})
    b = bootstrap(r, 40, seed=1)
    rb = apply_bootstrap(r, b)
    for k in ("I_m1", "gamma", "phi"):
        lo, hi = rb.parameters[k].ci95
        assert lo < r.parameters[k].value < hi
        assert rb.parameters[k].interval == "bootstrap"
    with pytest.raises(InputError, match="needs a time series"):
        bootstrap(fit(make_model("human.flesh_muscle"), FrequencyData(f.w, f.H)), 40)


# ----------------------------------------------------------------- bad input
def test_more_parameters_than_data_is_refused():
    w = np.array([1.0, 2.0])
    with pytest.raises(InputError, match="2 frequency bins .* cannot determine 8 parameters"):
        fit(make_model("human.servo_reflex"), FrequencyData(w, np.array([1 + 1j, 2 + 1j])), fixed={"la": 0.3})


def test_fix_rejects_unknown_and_out_of_domain_values():
    w = np.logspace(0, 2, 20)
    d = FrequencyData(w, sh_flesh_muscle(200, 0.36, 1.5, 0, w))
    m = make_model("human.flesh_muscle")
    with pytest.raises(InputError, match="no parameter 'Kx'"):
        fit(m, d, fixed={"Kx": 1.0})
    with pytest.raises(InputError, match="--fix I_m1: must be > 0"):
        fit(m, d, fixed={"I_m1": -1.0})
    with pytest.raises(StrongarmError, match="unknown model"):
        make_model("human.spring")


# ----------------------------------------------------------------- App. A
def test_part2_appendix_a_and_published_arm_parameters_round_trip():
    from strongarm.identify.reproduce import appendix_a_rows

    rows = appendix_a_rows()
    got = {(r.block.split(",")[0], r.quantity): r for r in rows}
    assert got[("G_p", "omega_e")].identified == pytest.approx(27.0, rel=1e-6)
    assert got[("G_p", "zeta_e")].identified == pytest.approx(0.45, rel=1e-6)
    assert got[("G_p", "Kq_over_Dm")].identified == pytest.approx(533.7, rel=1e-6)
    assert max(r.rel_error for r in rows) < 1e-6
    assert {"I_m1", "gamma", "phi", "J", "B", "K", "Gp", "Gv", "E", "d1", "d2"} <= {r.quantity for r in rows}
    assert "omega_e" in [r.quantity for r in rows]


def test_servo_reflex_from_the_fad_simulator():
    """Gadi et al.'s device with reflex delays d1 = 25 ms, d2 = 50 ms, the person passive (theta_vd = 0),
    a random load on the block; S_h = -f_eh/y_e from the simulator (RK4, 1 ms, 60 s).  The estimated
    response is within 1 % of the block model's (median over the bins), and the fit returns the flesh
    stiffness E, the arm inertia J and the velocity-reflex delay d2 to within 2 %.  The position-reflex
    term K Gp e^{-s d1} is not resolved at this accuracy: the fit puts Gp on its bound and says so."""
    from scipy.signal import butter, sosfilt

    from strongarm.config import load_example
    from strongarm.sim.engine import simulate
    from strongarm.sim.inputs import Signal
    from strongarm.sim.run import config_model

    cfg = load_example("gadi2013", sets=["human.d1=0.025", "human.d2=0.05"])
    dt, T = 1e-3, 60.0
    t = np.arange(0, T + dt / 2, dt)
    r = 50 * sosfilt(butter(4, 2 * 20 * dt, output="sos"), np.random.default_rng(0).standard_normal(t.size))
    res = simulate(config_model(cfg, None), Signal("csv", {}, (t, 0 * t)), Signal("csv", {}, (t, r)),
                   duration=T, dt=dt, initial="rest")
    f = frf_from_time(TimeData(res.t, dict(res.signals), "sim"), "y_e", "f_eh", nperseg=4096, sign=-1)
    f = f.subset((f.coherence > 0.5) & (f.w < 2 * np.pi * 15))
    p = [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.025, 0.05]
    assert np.median(np.abs(f.H / sh_servo_block(p, f.w) - 1)) < 0.01
    rr = fit(make_model("human.servo_reflex"), f, fixed={"la": 0.35})
    for k, v in (("E", 920.0), ("J", 0.1), ("d2", 0.05)):
        assert rr.parameters[k].value == pytest.approx(v, rel=0.02), k
    if rr.parameters["Gp"].at_bound:
        assert any("Gp" in n and "bound" in n for n in rr.notes)


def test_a_parameter_on_its_bound_does_not_narrow_the_others_intervals(tmp_path, capsys):
    """A servo-reflex fit (0.5 % noise) that ends with d1 on its bound 0: the other parameters'
    intervals used to be conditional on d1 = 0 (K = 3.41 [3.35, 3.47] against the true 4.0).  At
    d1 = 0 the derivative in d1 is collinear with the one in B, so the linearisation cannot bound
    them: every reported interval now holds the truth (unbounded where it must be) and the tool
    says which direction is not identified."""
    import json as _json

    from recordings import servo_frf_csv
    from strongarm.cli import main as _main

    true = dict(J=0.1, B=0.89, K=4.0, Gp=2.0, Gv=0.3, E=920.0, la=0.35, d1=0.030, d2=0.020)
    f = tmp_path / "arm.csv"
    servo_frf_csv(f, list(true.values()), np.random.default_rng(7))
    code = _main(["identify", str(f), "--model", "human.servo_reflex", "--fix", "la=0.35", "--fix", "J=0.1",
                  "--fix", "Gv=0.3", "--json"])
    out, err = capsys.readouterr()
    assert code == 0, err
    d = _json.loads(out)
    P = d["parameters"]
    assert P["d1"]["value"] == 0.0  # the case this test is about: d1 ends on its bound
    for k in ("B", "K", "Gp", "E", "d2"):
        lo, hi = P[k]["ci95"]  # JSON null: an unbounded end
        lo, hi = -np.inf if lo is None else lo, np.inf if hi is None else hi
        assert lo <= true[k] <= hi, (k, P[k], true[k])
    assert any("not identifiable" in n and "d1" in n for n in d["notes"])
