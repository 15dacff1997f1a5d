"""The small-gain condition's fast evaluation is its plain evaluation, bit for bit: the compiled
frequency response against ``TF.freqresp``, the memoised roots against ``_poly.roots``, and whole
results against the ones computed without either."""

import numpy as np
import pytest

from strongarm import _poly
from strongarm.analysis import _freqgrid as FG
from strongarm.analysis import small_gain as SG
from strongarm.config import build_system, load_config
from strongarm.system import cancel_s

CASES = [("gadi2013", [("human.d1", 0.02), ("human.d2", 0.05)], None), ("gadi2013", [("controller.KA", 137.0)], None),
         ("kazerooni_part2", [], None), ("kazerooni_part2", [("compensator.Kh", 40.0)], "constrained"),
         ("kazerooni1990", [("compensator.alpha", 0.3)], None)]


def _functions(system):
    from strongarm.lti import as_tf

    L, R = SG.sides(system)
    out = SG._blocks(system) + [L[0, 0], R[0, 0], as_tf(0.0), as_tf(2.5)]  # zero and constant too
    if not L[0, 0].is_zero:
        out.append(cancel_s(L[0, 0] / R[0, 0]))
    return out


def same_bits(a, b):
    a, b = np.asarray(a), np.asarray(b)
    if a.shape != b.shape or a.dtype != b.dtype:
        return False
    a, b = np.atleast_1d(a), np.atleast_1d(b)
    return np.array_equal(a.view(float), b.view(float), equal_nan=True)


@pytest.mark.parametrize("name,sets,variant", CASES)
def test_compiled_response_is_freqresp_bit_for_bit(name, sets, variant):
    system = build_system(load_config(name, sets, variant))
    w = np.concatenate([np.logspace(-5, 6, 3001), [1.0, 1e9]])
    for tf in _functions(system):
        f = FG.FrequencyResponse(tf, system.delays)
        with np.errstate(all="ignore"):  # w = 0 on a pole at the origin: inf either way
            assert same_bits(f(np.array([0.0])), tf.freqresp(np.array([0.0]), system.delays))
        assert same_bits(f(w), tf.freqresp(w, system.delays))
        for x in (np.array([2.345]), np.array(17.0), np.array([0.5, 60.0])):  # the refinement's short arrays
            assert same_bits(f(x), tf.freqresp(x, system.delays))
        assert same_bits(f.magnitude(w), np.abs(tf.freqresp(w, system.delays)))


def test_memoised_roots_are_keyed_on_the_exact_coefficients():
    c = np.array([1.0, 0.3, 40.0, 2.0])
    r = FG._roots(c)  # unpolished: only where the grid's points go depends on them
    assert same_bits(r, _poly.roots(c, polish=0)) and FG._roots(c.copy()) is r
    assert np.allclose(np.sort_complex(r), np.sort_complex(_poly.roots(c)), rtol=1e-12, atol=0)
    d = c.copy()
    d[2] = np.nextafter(d[2], 1e3)  # one ulp: a different polynomial, a different entry
    assert FG._roots(d) is not r and same_bits(FG._roots(d), _poly.roots(d, polish=0))
    with pytest.raises(ValueError):
        FG._roots(c)[0] = 0.0  # shared: read-only


class _Plain:
    """The evaluation the fast one replaced."""

    def __init__(self, tf, delays):
        self.tf, self.delays = tf, delays

    def __call__(self, w):
        return self.tf.freqresp(w, self.delays)

    def magnitude(self, w):
        return np.abs(self(w))


def _mimo(cfg):
    """Two copies of the SISO system side by side: the MIMO form, with zero entries."""
    from strongarm.lti import TFMatrix
    from strongarm.models import compensators as C
    from strongarm.models.extender import from_transfer
    from strongarm.system import CoupledSystem

    s1 = build_system(cfg)
    b = s1.blocks
    diag = lambda k: TFMatrix.diag([b[k][0, 0]] * 2)
    return CoupledSystem(from_transfer(diag("G_e"), diag("S_eh"), diag("S_en")), s1.human, s1.environment,
                         C.transfer(diag("H1"), diag("H2"), n=2))


@pytest.mark.parametrize("name,sets,variant", CASES + [("mimo", [], None)])
def test_small_gain_results_equal_the_plain_evaluation(monkeypatch, name, sets, variant):
    if name == "mimo":
        cfg = load_config("kazerooni_part2", [], "constrained")
        build = _mimo
    else:
        cfg = load_config(name, sets, variant)
        build = build_system
    fast = SG.small_gain(build(cfg))
    fast_again = SG.small_gain(build(cfg))  # roots from the memo now
    monkeypatch.setattr(SG, "FrequencyResponse", _Plain)
    monkeypatch.setattr(FG, "_roots", lambda c: _poly.roots(c, polish=0))  # unmemoised
    plain = SG.small_gain(build(cfg))
    for r in (fast, fast_again):
        assert (r.holds, r.inequality_holds, r.premise_holds, r.form, r.notes) == \
            (plain.holds, plain.inequality_holds, plain.premise_holds, plain.form, plain.notes)
        assert r.worst_ratio == plain.worst_ratio and r.worst_frequency_rad_s == plain.worst_frequency_rad_s
        assert same_bits(r.omega, plain.omega) and same_bits(r.lhs, plain.lhs) and same_bits(r.rhs, plain.rhs)


def test_the_nominal_loop_is_kept_by_value_across_config_loads(monkeypatch):
    """A config loaded again with only the compensator changed (a designer slider) reuses the
    nominal loop's roots; a changed human model does not, and the verdicts are those computed afresh."""
    import strongarm.analysis.small_gain as sg
    from strongarm.config import build_system, load_config

    calls = []
    real = sg.stability
    monkeypatch.setattr(sg, "stability", lambda system: calls.append(1) or real(system))
    sg._NOMINAL.clear()
    a = build_system(load_config("gadi2013", [("controller.KA", 120.0)]))
    b = build_system(load_config("gadi2013", [("controller.KA", 130.0)]))
    c = build_system(load_config("gadi2013", [("human.K", 5.0)]))
    ra = sg._nominal_stable(a)
    assert len(calls) == 1
    rb = sg._nominal_stable(b)
    assert len(calls) == 1 and rb[0] == ra[0] and np.array_equal(rb[2], ra[2])
    rc = sg._nominal_stable(c)
    assert len(calls) == 2
    sg._NOMINAL.clear()
    fresh = sg._nominal_stable(c)
    assert fresh[0] == rc[0] and np.array_equal(fresh[2], rc[2])
    assert sg.small_gain(b).holds == sg.small_gain(build_system(load_config("gadi2013", [("controller.KA", 130.0)]))).holds


@pytest.mark.parametrize("zeta", [0.3, 0.05, 0.003, 1e-5])
def test_the_zoom_finds_a_resonance_peak_as_its_closed_form_gives_it(zeta):
    """The vectorised zoom of the peaks (all brackets at once) against the closed form of a
    second-order resonance, ``max |1 / (1 - r^2 + 2 j zeta r)| = 1 / (2 zeta sqrt(1 - zeta^2))`` at
    ``r = sqrt(1 - 2 zeta^2)``, and against scipy's bounded Brent on the same bracket; brackets given
    together give what each gives alone."""
    from scipy.optimize import minimize_scalar

    w0 = 37.0
    calls = []

    def fn(w):
        calls.append(np.size(w))
        r = np.asarray(w) / w0
        return 1.0 / np.abs(1.0 - r * r + 2j * zeta * r)

    peak, w_peak = 1.0 / (2 * zeta * np.sqrt(1 - zeta**2)), w0 * np.sqrt(1 - 2 * zeta**2)
    brackets = [(w0 / 3, 3 * w0), (w_peak * (1 - zeta), w_peak * (1 + 0.5 * zeta)), (1e-3, 1e5)]
    got = FG._zoom(fn, brackets)
    assert len(calls) < 20  # one call a round, every bracket in it
    for val, w in got:
        assert val == pytest.approx(peak, rel=1e-12) and val <= peak * (1 + 1e-14)
        assert w == pytest.approx(w_peak, rel=1e-6)
    alone = [FG._zoom(fn, [b])[0] for b in brackets]
    assert [v for v, _ in alone] == [v for v, _ in got]
    brent = minimize_scalar(lambda x: -fn(10.0**x), bounds=(np.log10(w0 / 3), np.log10(3 * w0)), method="bounded",
                            options={"xatol": 1e-13})
    assert got[0][0] >= -brent.fun * (1 - 1e-12)


def test_the_zoom_takes_a_value_it_cannot_evaluate_as_unbounded():
    def fn(w):
        v = 1.0 / (1.0 + (np.asarray(w) - 5.0) ** 2)
        return np.where(np.abs(np.asarray(w) - 8.0) < 1.0, np.nan, v)  # wider than a first-round spacing
    (a, _), (b, wb) = FG._zoom(fn, [(1.0, 20.0), (3.0, 7.0)])
    assert a == np.inf  # the NaN near w = 8 is sampled: the conservative answer
    assert b == pytest.approx(1.0, rel=1e-12) and wb == pytest.approx(5.0, rel=1e-6)
