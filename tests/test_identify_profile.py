"""Profile-likelihood intervals (identify/profile.py): exact for a linear model, covering where the
linearised interval misses (the servo-reflex arm), checked against a dense scan written here, and
the coverage of the intervals the tool reports over 200 seeds."""

import numpy as np
import pytest
from scipy.optimize import least_squares
from scipy.stats import norm, t as student_t

from strongarm.errors import InputError
from strongarm.identify.data import FrequencyData, load_data
from strongarm.identify.fit import fit
from strongarm.identify.models import make_model
from strongarm.identify.profile import XTOL_REL, profile


def _noise(rng, std, n):
    return std / np.sqrt(2) * (rng.standard_normal(n) + 1j * rng.standard_normal(n))


def _impedance(I, B, K, d, w):
    s = 1j * w
    return (I * s**2 + B * s + K) * np.exp(-s * d)


# ----------------------------------------------------------------- a linear model: profile = Jacobian
@pytest.mark.parametrize("absolute", [True, False])
def test_profile_of_a_linear_model_is_the_jacobian_interval(absolute):
    """S_h = I s^2 + B s + K is linear in I, B, K: the re-optimised residual is exactly quadratic in
    each, so the profile interval is p +- q sd (q from the normal with a known std, Student's t with
    the residual variance otherwise), and the Delta chi^2 at the linearised ends is q^2."""
    w = np.logspace(-0.5, 1.5, 30)
    H0 = _impedance(0.143, 1.0, 3.0, 0.0, w)
    rng = np.random.default_rng(1)
    std = 0.03 * np.abs(H0)
    d = FrequencyData(w, H0 + _noise(rng, std, w.size), std=std if absolute else None)
    r = fit(make_model("human.impedance"), d, n_starts=1, profile="never")
    pr = profile(r, mode="always")
    q = norm.ppf(0.975) if absolute else student_t.ppf(0.975, r.dof)
    for k in ("I", "B", "K"):
        P, iv = r.parameters[k], pr.intervals[k]
        lo, hi = P.value - q * P.std, P.value + q * P.std  # P.std: the delta-method standard error of p
        assert iv.lo.kind == iv.hi.kind == "root"
        np.testing.assert_allclose(iv.ci95, (lo, hi), rtol=0, atol=10 * XTOL_REL * q * P.std)
        np.testing.assert_allclose([iv.lo.dchi2_linear, iv.hi.dchi2_linear], [q**2, q**2], rtol=1e-6)


# ----------------------------------------------------------------- servo-reflex: linearised misses
#: the first person of the chain test (tests/test_chain.py), recorded the same way (0.5 % noise, rng 7)
PERSON = dict(J=0.1, B=0.89, K=4.0, Gp=2.0, Gv=0.3, E=920.0, la=0.35, d1=0.050, d2=0.040)
FIX = {"la": 0.35, "J": 0.1, "Gv": 0.3}


def _servo_S_h(p, w):
    """S_h of the servo-reflex arm, written out here from Gadi et al. eqs 3-7 (theta_vd = 0)."""
    s = 1j * w
    M = p["J"] * s**2 + p["B"] * s + p["K"] * (1 + p["Gp"] * np.exp(-s * p["d1"]) + p["Gv"] * s * np.exp(-s * p["d2"]))
    return 1.0 / (1.0 / p["E"] + p["la"] ** 2 / M)


def _scan(d, est, name, grid, free):
    """The re-optimised sum of squared relative residuals (the fit's weights 1/|H| without a std
    column) with ``name`` held at each value of ``grid``, by scipy least_squares from the estimate
    and from the neighbouring grid point's solution (the lower kept), walking out from the estimate."""
    others = [k for k in free if k != name]
    lb = [0.0 if k != "E" else 1.0 for k in others]
    ub = [0.2 if k.startswith("d") else np.inf for k in others]

    def cost_at(v, x0):
        def res(x):
            p = dict(est, **dict(zip(others, x)), **{name: v})
            e = (_servo_S_h(p, d.w) - d.H) / np.abs(d.H)
            return np.concatenate([e.real, e.imag])
        sol = least_squares(res, np.clip(x0, lb, ub), bounds=(lb, ub), x_scale="jac", ftol=1e-12, xtol=1e-12,
                            gtol=1e-12, max_nfev=3000)
        return 2 * sol.cost, sol.x

    x_est = np.array([est[k] for k in others])
    out = np.empty(grid.size)
    i0 = int(np.argmin(np.abs(grid - est[name])))
    for order in (range(i0, grid.size), range(i0 - 1, -1, -1)):
        prev = x_est
        for i in order:
            c, x = min(cost_at(grid[i], x_est), cost_at(grid[i], prev), key=lambda t: t[0])
            out[i], prev = c, x
    return out


def test_profile_covers_the_truth_where_the_linearised_interval_misses(tmp_path):
    """The servo-reflex arm (K, Gp, d1 correlate at |r| > 0.99), 0.5 % relative noise: the linearised
    95 % intervals of this recording miss the true K, Gp and d1; the profile intervals the fit now
    reports hold every true value.  Each profile end is checked against a dense scan of the
    re-optimised residual computed here (the model written out, scipy least_squares): the scan
    crosses the threshold q^2 s^2 within a tenth of its grid spacing of the profile's end."""
    from recordings import servo_frf_csv

    f = tmp_path / "arm.csv"
    servo_frf_csv(f, list(PERSON.values()), np.random.default_rng(7))
    d = load_data(f, {})
    m = make_model("human.servo_reflex")
    lin = fit(m, d, fixed=FIX, profile="never")
    missed = [k for k in lin.free if not lin.parameters[k].ci95[0] <= PERSON[k] <= lin.parameters[k].ci95[1]]
    assert {"K", "Gp", "d1"} <= set(missed), missed  # the case: the linearisation fails here
    r = fit(m, d, fixed=FIX)  # profile="auto", the default
    for k in r.free:
        lo, hi = r.parameters[k].ci95
        assert lo <= PERSON[k] <= hi, (k, (lo, hi), PERSON[k])
    for k in ("K", "Gp", "d1"):
        assert r.parameters[k].interval == "profile"
    assert any(n.startswith("intervals: profile likelihood for") and "K (" in n for n in r.notes)

    est = dict(PERSON, **r.values())
    s2 = r.cost / r.dof
    level = student_t.ppf(0.975, r.dof) ** 2 * s2
    for k in ("K", "Gp", "d1"):
        lo, hi = r.parameters[k].ci95
        grid = np.linspace(lo - 0.2 * (hi - lo), hi + 0.2 * (hi - lo), 61)  # no grid point on an end
        g = _scan(d, est, k, grid, [n for n in r.free]) - r.cost - level
        assert np.all(g[(grid > lo) & (grid < hi)] < 1e-9 * level), k  # inside: within the threshold
        assert g[0] > 0 and g[-1] > 0, k  # the scan leaves the threshold on both sides
        step = grid[1] - grid[0]
        for end, side in ((lo, -1), (hi, 1)):
            j = int(np.searchsorted(grid, end))  # grid[j-1] < end <= grid[j]
            a, b = (j - 1, j)
            cross = grid[a] + (grid[b] - grid[a]) * (-g[a]) / (g[b] - g[a])  # interpolated crossing
            assert g[a] * g[b] <= 0, (k, side, g[a], g[b])
            assert abs(cross - end) < 0.1 * step, (k, side, cross, end, step)


# ----------------------------------------------------------------- coverage over 200 seeds
def test_reported_intervals_cover_the_truth_90_to_99_percent_over_200_seeds():
    """S_h = (I s^2 + B s + K) e^{-s delay} (a gain against a delay), 12 bins 0.3-10 rad/s, complex
    noise of known std, 30 % of |S_h| per bin: far from the linear regime, so the fit's profile
    check replaces a good part of the linearised intervals.  Over 200 seeds, every parameter's
    reported 95 % interval (whichever kind the fit chose) covers the truth in 90-99 % of them."""
    true = dict(I=0.143, B=1.0, K=3.0, delay=0.03)
    w = np.logspace(-0.5, 1.0, 12)
    H0 = _impedance(*true.values(), w)
    std = 0.3 * np.abs(H0)
    m = make_model("human.impedance", FrequencyData(w, H0), delay=True)
    rng = np.random.default_rng(20261217)
    n = 200
    hits = dict.fromkeys(true, 0)
    kinds: dict = {}
    for _ in range(n):
        r = fit(m, FrequencyData(w, H0 + _noise(rng, std, w.size), std=std), n_starts=1)
        for k, v in true.items():
            lo, hi = r.parameters[k].ci95
            hits[k] += lo <= v <= hi
            kinds[r.parameters[k].interval.split(" (")[0]] = kinds.get(r.parameters[k].interval.split(" (")[0], 0) + 1
    cover = {k: h / n for k, h in hits.items()}
    print("coverage", cover, "interval kinds", kinds)
    assert all(0.90 <= c <= 0.99 for c in cover.values()), (cover, kinds)
    assert kinds.get("profile", 0) >= 0.2 * n * len(true), kinds  # the profile intervals are exercised
    assert kinds.get("jacobian", 0) > 0, kinds  # and so are the ones it confirmed


# ----------------------------------------------------------------- bounds, modes, bad input
def test_a_profile_reaching_a_bound_is_one_sided_and_said_so():
    """A delay whose profile stays within the threshold down to 0 (a 1 ms delay, 10 % noise, up to
    10 rad/s): its interval ends at the bound 0 and the notes say it is one-sided."""
    w = np.logspace(-0.5, 1.0, 20)
    H0 = _impedance(0.143, 1.0, 3.0, 0.001, w)
    std = 0.1 * np.abs(H0)
    d = FrequencyData(w, H0 + _noise(np.random.default_rng(3), std, w.size), std=std)
    r = fit(make_model("human.impedance", d, delay=True), d, profile="always")
    P = r.parameters["delay"]
    assert P.interval == "profile (one-sided)" and P.ci95[0] == 0.0 and P.ci95[1] > 0.001
    assert r.profile.intervals["delay"].lo.kind == "bound"
    assert any(n.startswith("one-sided interval: delay: its lower end is the bound 0") for n in r.notes)


def test_profile_modes_and_bad_input():
    w = np.logspace(-0.5, 1.5, 30)
    d = FrequencyData(w, _impedance(0.143, 1.0, 3.0, 0.0, w) * (1 + _noise(np.random.default_rng(2), 0.02, 30)))
    m = make_model("human.impedance")
    never = fit(m, d, profile="never")
    assert never.profile is None and all(never.parameters[k].interval == "jacobian" for k in "IBK")
    auto = fit(m, d)  # nearly linear: every Jacobian interval is confirmed, and kept
    assert all(auto.parameters[k].interval == "jacobian (profile-checked)" for k in "IBK")
    assert all(auto.parameters[k].ci95 == never.parameters[k].ci95 for k in "IBK")
    with pytest.raises(InputError, match="--profile: must be auto, always or never"):
        fit(m, d, profile="sometimes")
    with pytest.raises(InputError, match="profile Kx: is not a free parameter"):
        profile(never, ["Kx"])
