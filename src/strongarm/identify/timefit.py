"""Time-domain refinement: an output-error fit on the recorded samples, warm-started from the spectral fit.

The Welch estimate of a frequency response is biased by the window's leakage
(1-2 % near a resonance with the default segments), so a fit to it returns
the parameters only to that accuracy however clean the recording.  The
refinement fits the recorded samples themselves: with ``y_hat(theta)`` the
model's output simulated *exactly as the data's sampling implies* and ``y`` the
recording, it minimises ``sum_c sum_k ((y_hat_c[k] - y_c[k]) / sigma_c)^2``
(:func:`scipy.optimize.least_squares`, the same fitted coordinates and bounds
as the spectral fit, from its solution).  Two simulators:

``lti`` (:class:`LtiPredictor`, open loop, ``tf:NZ/NP`` with ``NZ <= NP``)
    ``y = N(s)/D(s) e^{-s d} u`` with the recorded input ``u`` taken as
    piecewise linear between its samples (first-order hold, what
    :func:`scipy.signal.lsim` assumes) or piecewise constant (zero-order hold,
    ``hold="zoh"``; a digital command).  The delay ``d = (m + f) dt`` is an
    integer shift ``m`` plus a fraction ``f``: each step ``[t_k, t_k + dt]``
    sees the delayed input linear on ``[0, f dt]`` and on ``[f dt, dt]``, and
    both pieces are integrated exactly in the modal form (the
    ``phi_1, phi_2`` functions of each pole and piece), so the discretisation is
    exact for the hold, not an approximation of order ``dt``.  The input is 0
    before the record and the state at rest at its start.

``config`` (:class:`ConfigPredictor`, closed loop, every block ``--into`` can hold)
    The fitted block put into the config (:func:`strongarm.identify.writeconfig.fitted_raw`;
    a ``tf:`` model as ``human.S_h``) and the coupled system simulated by
    strongarm's own simulator (:func:`strongarm.sim.engine.simulate`, RK4 at
    the recording's step, from rest) driven by the recorded excitation (the
    load on the environment side, and the person's input when recorded, else
    0: a passive person); the recorded outputs (``y_e``, ``f_eh`` by default)
    are compared.  For a recording made by that simulator with the same
    config this reproduces the data to rounding error, so noise-free data
    return their parameters to the optimiser's tolerance; for a real
    recording it assumes the config's device model is right (its error goes
    into the fitted block).

Jacobian and steps: the ``lti`` predictor's own sensitivities (:func:`foh_delay_sensitivities`, exact
for the hold: one simulation and one extra filter per pole per Jacobian); for the ``config`` predictor
central differences (``3-point``: two simulations per parameter).  The steps are scipy's ``dogbox``
trust region.  Both matter for ill-conditioned fits such as the servo-reflex arm's, whose position
reflex ``K Gp e^{-s d1}`` is nearly absorbed by ``J, B, K`` (a weak direction about 1e-7 of the
strongest): forward differences (error about 1e-6 of each column: the simulator's rounding, 3e-14 of
its peaks, over a ``sqrt(eps)`` step) swamp that direction, and the reflective ``trf`` steps, even with
central differences, crawl along it (steps of 7e-5, hundreds of iterations, stopped short of the
truth); with both, a noise-free recording made by the simulator returns every parameter to about 1e-9
in some 15 evaluations (tests/test_identify_time.py).

Weights: ``sigma_c`` is first the RMS of channel ``c``, then, once converged,
the RMS of its residual (unless that is at rounding level), and the fit is
repeated from there; the covariance is ``s^2 (J^T J)^-1`` with the Jacobian of
the weighted residual and ``s^2 = RSS / (N - p)`` (Student's t intervals),
which is honest for white measurement noise on the outputs (a test checks
coverage).  Coloured noise (the person's own activity) makes these intervals
too narrow: the residual whiteness test says so in the notes.
"""

from __future__ import annotations

import copy
import math
from dataclasses import replace

import numpy as np
from scipy.optimize import least_squares
from scipy.signal import lfilter

from ..errors import InputError, ModelError, StrongarmError
from .data import TimeData
from .fit import FitResult, intervals
from .fitcore import without_interval_notes
from .models import Model
from .quality import nrmse, vaf_pct, whiteness

__all__ = ["LtiPredictor", "ConfigPredictor", "refine", "foh_delay_response", "foh_delay_sensitivities"]


# ------------------------------------------------------------------ exact discretisation
def _phi12(x: complex) -> tuple[complex, complex]:
    """``phi1 = (e^x - 1)/x`` and ``phi2 = (e^x - 1 - x)/x^2`` (series near 0, where the closed forms cancel)."""
    if abs(x) < 0.5:
        p1 = p2 = 0.0
        term = 1.0  # x^k / k!
        for k in range(24):
            p1 += term / (k + 1)
            p2 += term / ((k + 1) * (k + 2))
            term *= x / (k + 1)
        return p1, p2
    ex = np.exp(x)
    return (ex - 1.0) / x, (ex - 1.0 - x) / x**2


def _piece(lam: complex, h: float) -> tuple[complex, complex, complex]:
    """``(phi, g_a, g_b)`` of ``z' = lam z + v`` over ``h`` with ``v`` linear from ``a`` to ``b``:
    ``z(h) = phi z(0) + g_a a + g_b b``, exactly: ``phi = e^{lam h}``, ``g_b = h phi2(lam h)``,
    ``g_a = h (phi1 - phi2)`` (checked against ``expm`` of the augmented matrix in the tests)."""
    x = complex(lam) * h
    p1, p2 = _phi12(x)
    return np.exp(x), h * (p1 - p2), h * p2


def _modes(lam: np.ndarray):
    """``(lam_i, weight)`` of the modes to filter: a real pole once (weight 1, as a real number), one of each
    complex-conjugate pair (weight 2: the other's contribution is the conjugate); every pole (weight 1)
    when the roots do not come in exact conjugate pairs."""
    up, low = lam[lam.imag > 0], lam[lam.imag < 0]
    real = lam[lam.imag == 0]
    if up.size != low.size or not np.array_equal(np.sort_complex(up.conj()), np.sort_complex(low)):
        return [(complex(v), 1.0) for v in lam]
    return [(float(v.real), 1.0) for v in real] + [(complex(v), 2.0) for v in up]


def _held_input(u, delay: float, dt: float, hold: str):
    """The recorded input ``u`` (samples ``dt`` apart) delayed by ``delay`` and held between
    samples: ``(f, u0, u1, v0, v2)`` with ``delay = (m + f) dt``, ``u0 = u[k-m-1]``, ``u1 = u[k-m]``
    (zero before the record), ``v0`` the held input at ``t_k`` and, for ``foh``, ``v2`` at
    ``t_k + dt`` (None for ``zoh``)."""
    n = u.size
    m_int = int(math.floor(delay / dt + 1e-12))
    f = float(delay / dt - m_int)
    if f < 1e-12:
        f = 0.0

    def shifted(k):  # u[j - k] for j = 0..n-1, zero before the record
        out = np.zeros(n)
        if k < n:
            if k >= 0:
                out[k:] = u[: n - k]
            else:
                out[: n + k] = u[-k:]
        return out

    u0, u1 = shifted(m_int + 1), shifted(m_int)
    if hold == "foh":
        um = shifted(m_int - 1)  # u[k-m+1]
        return f, u0, u1, f * u0 + (1 - f) * u1, f * u1 + (1 - f) * um
    if hold == "zoh":
        return f, u0, u1, (u0 if f > 0 else u1), None
    raise InputError(f"must be foh or zoh, got {hold!r}", "hold")


def _check_distinct(lam) -> None:
    """Refuse repeated poles, for which the modal discretisation is singular."""
    if lam.size > 1:
        sep = np.where(np.eye(lam.size, dtype=bool), np.inf, np.abs(lam[:, None] - lam[None, :]))
        if sep.min() <= 1e-9 * max(float(np.abs(lam).max()), 1e-300):
            raise ModelError("repeated poles: the modal discretisation is singular", "--model")


def foh_delay_response(num, den, delay: float, u, dt: float, hold: str = "foh") -> np.ndarray:
    """Samples of ``y = num(s)/den(s) e^{-s delay} u`` (exact for the hold; see the module docstring).

    ``num``, ``den``: highest power first, ``len(num) <= len(den)``; ``u``: input samples at
    step ``dt`` (s), zero before the first; ``hold``: ``"foh"`` (piecewise linear) or ``"zoh"``.
    Raises :class:`ModelError` when ``den`` has repeated poles (the modal form is then singular).
    """
    num = np.trim_zeros(np.atleast_1d(np.asarray(num, float)), "f")
    den = np.trim_zeros(np.atleast_1d(np.asarray(den, float)), "f")
    if den.size == 0 or num.size > den.size:
        raise ModelError("needs a proper transfer function (NZ <= NP)", "--model")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den)) and math.isfinite(delay) and delay >= 0):
        raise ModelError("non-finite coefficients or delay", "--model")
    u = np.asarray(u, float)
    num, den = num / den[0], den / den[0]
    d0 = num[0] if num.size == den.size else 0.0
    r = np.polysub(num, d0 * den) if num.size == den.size else num
    r = np.trim_zeros(r, "f") if np.any(r) else np.zeros(1)
    lam = np.roots(den)
    f, u0, u1, v0, v2 = _held_input(u, delay, dt, hold)
    y = d0 * v0
    if lam.size == 0:
        return y
    _check_distinct(lam)
    # partial fractions: r(s)/den(s) = sum c_i / (s - lam_i)
    dden = np.polyder(den)
    for (lam_i, wgt), c_i in zip(_modes(lam), (np.polyval(r, lm) / np.polyval(dden, lm) for lm, _ in _modes(lam))):
        if hold == "foh":
            p1, a1, b1 = _piece(lam_i, f * dt)
            p2, a2, b2 = _piece(lam_i, (1 - f) * dt)
            phi = p1 * p2
            w = (p2 * a1) * v0 + (p2 * b1 + a2) * u1 + b2 * v2
        else:
            # zoh: the delayed input holds u[k-m-1] on [0, f dt] then u[k-m] on [f dt, dt]
            p1, a1, b1 = _piece(lam_i, f * dt)
            p2, a2, b2 = _piece(lam_i, (1 - f) * dt)
            phi = p1 * p2
            w = p2 * (a1 + b1) * (u0 if f > 0 else u1) + (a2 + b2) * u1
        if isinstance(lam_i, float):  # a real pole: real coefficients, a real filter
            phi, w, c_i = phi.real, w.real, c_i.real
        z = lfilter([0.0, 1.0], [1.0, -phi], w)  # z[k+1] = phi z[k] + w[k], z[0] = 0
        y = y + wgt * (c_i * z).real
    return y


def _dpieces(lam: complex, f: float, dt: float, hold: str):
    """The step's coefficients of one mode and their derivatives in ``lam``: ``(phi, gv0, gu1, gv2)``
    (``z[k+1] = phi z[k] + gv0 v0 + gu1 u1 + gv2 v2``; for ``zoh``, ``gv0`` multiplies the input held on
    ``[0, f dt]`` and ``gv2 = 0``), as an array of 4, and its derivative (a five-point central difference in
    ``lam dt`` with step 1e-3: the coefficients are entire functions of ``lam``, so its error is about
    1e-13 relative)."""
    def g(lm):
        p1, a1, b1 = _piece(lm, f * dt)
        p2, a2, b2 = _piece(lm, (1 - f) * dt)
        if hold == "foh":
            return np.array([p1 * p2, p2 * a1, p2 * b1 + a2, b2])
        return np.array([p1 * p2, p2 * (a1 + b1), a2 + b2, 0.0])

    h = 1e-3 / dt
    lam = complex(lam)
    dg = (g(lam - 2 * h) - 8 * g(lam - h) + 8 * g(lam + h) - g(lam + 2 * h)) / (12 * h)
    return g(lam), dg


def foh_delay_sensitivities(num, den, delay: float, u, dt: float, hold: str = "foh"):
    """``(y, J)``: the samples of :func:`foh_delay_response` and their derivatives, ``J`` with one column per
    ``num`` coefficient, per ``den[1:]`` coefficient (``den`` monic, ``den[0] = 1``) and for ``delay``.

    Sensitivity filtering in the modal form ``y = d0 v0 + sum_i c_i z_i`` (``c_i = N(lam_i)/D'(lam_i)``,
    ``z_i`` the exact mode states): ``dy/db_l = sum_i lam_i^(nz-l)/D'(lam_i) z_i`` (+ ``v0`` for ``b_0`` of a
    biproper model); ``dy/da_j`` through ``dlam_i/da_j = -lam_i^(np-j)/D'(lam_i)`` and ``dc_i/da_j``, with
    ``dz_i/dlam_i`` the state of the same recursion driven by the derivatives of its coefficients (one more
    filter per pole); ``dy/d(delay) = -dy/dt``, exact because the held input is shifted as a whole
    (``-sum_i c_i (lam_i z_i + v0) - d0 u'``).  Exact to rounding for the hold, like the response; ``None``
    for ``J`` when the delay derivative does not exist (a biproper model under a zero-order hold, whose
    output jumps with the delay).  Raises :class:`ModelError` like :func:`foh_delay_response`.
    """
    num = np.atleast_1d(np.asarray(num, float))
    den = np.atleast_1d(np.asarray(den, float))
    if den.size == 0 or den[0] != 1.0 or num.size > den.size:
        raise ModelError("needs a proper transfer function (NZ <= NP) with a monic denominator", "--model")
    if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den)) and math.isfinite(delay) and delay >= 0):
        raise ModelError("non-finite coefficients or delay", "--model")
    if hold not in ("foh", "zoh"):
        raise InputError(f"must be foh or zoh, got {hold!r}", "hold")
    u = np.asarray(u, float)
    n = u.size
    nb, npl = num.size, den.size - 1
    biproper = nb == den.size
    d0 = num[0] if biproper else 0.0
    f, u0, u1, v0, v2 = _held_input(u, delay, dt, hold)
    if hold == "foh":
        slope = (u1 - u0) / dt  # of the held input at t_k - delay, on the side of a larger delay
    else:
        if biproper:
            return foh_delay_response(num, den, delay, u, dt, hold), None
        v2 = np.zeros(n)
        slope = np.zeros(n)
    J = np.zeros((n, nb + npl + 1))
    y = d0 * v0
    if biproper:
        J[:, 0] = v0
    J[:, -1] = -d0 * slope
    lam = np.roots(den) if npl else np.zeros(0)
    _check_distinct(lam)
    dden, ddden, dnum = np.polyder(den), np.polyder(den, 2), np.polyder(num) if nb > 1 else np.zeros(1)
    uz = u0 if hold == "zoh" else v0  # the delayed input at t_k seen by d/d(delay) (its value after the shift)
    for lam_i, wgt in _modes(lam):
        (phi, ga, gb, gc), (dphi, dga, dgb, dgc) = _dpieces(lam_i, f, dt, hold)
        if isinstance(lam_i, float):  # a real pole: real coefficients, real filters
            phi, ga, gb, gc, dphi, dga, dgb, dgc = (float(v.real) for v in (phi, ga, gb, gc, dphi, dga, dgb, dgc))
        w = ga * v0 + gb * u1 + gc * v2
        z = lfilter([0.0, 1.0], [1.0, -phi], w)
        dz = lfilter([0.0, 1.0], [1.0, -phi], dphi * z + dga * v0 + dgb * u1 + dgc * v2)
        Dp = np.polyval(dden, lam_i)
        Nl = np.polyval(num, lam_i)
        c = Nl / Dp
        y = y + wgt * (c * z).real
        for l in range(nb):  # numerator coefficients, b_l of s^(nb-1-l)
            J[:, l] += wgt * (lam_i ** (nb - 1 - l) / Dp * z).real
        Npl, Dpp = np.polyval(dnum, lam_i), np.polyval(ddden, lam_i) if npl > 1 else 0.0
        for j in range(1, npl + 1):  # den[j], of s^(np-j)
            dl = -lam_i ** (npl - j) / Dp
            dDp = (npl - j) * lam_i ** (npl - j - 1) if npl > j else 0.0
            dc = Npl * dl / Dp - Nl / Dp**2 * (Dpp * dl + dDp)
            J[:, nb + j - 1] += wgt * (dc * z + c * dl * dz).real
        J[:, -1] -= wgt * (c * (lam_i * z + uz)).real
    return y, J


# ------------------------------------------------------------------ predictors
class LtiPredictor:
    """Open-loop ``tf:NZ/NP`` (with its delay) driven by a recorded input column (see the module docstring)."""

    kind = "lti"

    def __init__(self, model: Model, data: TimeData, input_col: str, output_col: str, hold: str = "foh"):
        o = model.options
        if "nz" not in o:
            raise InputError(f"the open-loop time-domain fit is for tf: models; {model.name} needs a config "
                             "(--into) to be simulated in", "--time-domain")
        if o["nz"] > o["np"]:
            raise InputError(f"{model.name} is improper (NZ > NP): it cannot be simulated from its input alone; "
                             "give --into CONFIG to simulate it as the arm's S_h", "--time-domain")
        if hold not in ("foh", "zoh"):
            raise InputError(f"must be foh or zoh, got {hold!r}", "--hold")
        self.model, self.hold = model, hold
        # dy/d(delay) of a biproper model under a zero-order hold does not exist (its output jumps)
        self.has_sensitivities = not (hold == "zoh" and o["nz"] == o["np"])
        self.u = data.column(input_col, "input")
        self.y = {output_col: data.column(output_col, "output")}
        self.dt = data.dt
        self.description = (f"{model.name} driven by the recorded {input_col!r} under a "
                            f"{'first' if hold == 'foh' else 'zero'}-order hold, exact discretisation with the "
                            "delay as an integer + fractional sample shift, from rest")

    def predict(self, p) -> dict:
        o = self.model.options
        sc = self.model.scale
        q = np.asarray(p, float) * sc
        nb = o["nz"] + 1
        num = q[:nb]
        den = np.r_[1.0, q[nb:nb + o["np"]]]
        d = float(q[-1]) if o["delay"] else 0.0
        (name,) = self.y
        return {name: foh_delay_response(num, den, d, self.u, self.dt, self.hold)}

    def sensitivities(self, p):
        """``({output: y}, {output: dy/dp})`` at ``p`` (the model's parameters, before its scale), by
        :func:`foh_delay_sensitivities`; ``None`` for the derivatives where they do not exist (then
        :func:`refine` uses finite differences)."""
        o = self.model.options
        sc = self.model.scale
        q = np.asarray(p, float) * sc
        nb = o["nz"] + 1
        num = q[:nb]
        den = np.r_[1.0, q[nb:nb + o["np"]]]
        d = float(q[-1]) if o["delay"] else 0.0
        y, J = foh_delay_sensitivities(num, den, d, self.u, self.dt, self.hold)
        (name,) = self.y
        if J is None:
            return {name: y}, None
        if not o["delay"]:
            J = J[:, :-1]
        return {name: y}, {name: J * sc[None, :]}


class _Values:
    """What :func:`~strongarm.identify.writeconfig.fitted_block` reads of a result: the model's name and values."""

    class _V:
        def __init__(self, v):
            self.value = v

    def __init__(self, model: Model, p):
        sc = model.scale if model.scale is not None else np.ones(len(model.params))
        self.model = model.name
        self.parameters = {prm.name: self._V(float(v * s)) for prm, v, s in zip(model.params, p, sc)}


def _tf_as_S_h(model: Model, p) -> dict:
    o = model.options
    sc = model.scale
    q = np.asarray(p, float) * sc
    nb = o["nz"] + 1
    spec = {"num": [float(v) for v in q[:nb]], "den": [1.0] + [float(v) for v in q[nb:nb + o["np"]]]}
    if o["delay"] and q[-1] > 0:
        spec["delay"] = float(q[-1])
    return {"type": "impedance", "S_h": spec}


class ConfigPredictor:
    """The fitted block in a config, simulated by strongarm's simulator (see the module docstring).

    Parameters
    ----------
    model : Model
    cfg : LoadedConfig
        The config the block goes into (its device is taken as known).
    data : TimeData
    load : str or None
        Column of the external load on the environment side (the perturbation), or None.
    human : str or None
        Column of the person's input (``u_h``, ``theta_vd``), or None (0: a passive person).
    outputs : sequence of str
        Recorded columns compared with the simulated signals of the same names.
    initial : str
        ``"rest"`` or ``"equilibrium"`` (as the recording started).
    """

    kind = "config"

    def __init__(self, model: Model, cfg, data: TimeData, load: str | None = "r", human: str | None = None,
                 outputs=("y_e", "f_eh"), initial: str = "rest"):
        from ..sim.inputs import Signal
        from ..sim.run import settings

        if cfg is None:
            raise InputError(f"simulating {model.name} in the time domain needs the device: give --into CONFIG",
                             "--time-domain")
        self.model, self.cfg, self.initial = model, cfg, initial
        t = data.t - data.t[0]
        self.dt = data.dt
        self.duration = float(t[-1])
        self.n = data.n_samples
        zero = Signal("csv", {"file": "(none)", "column": "0"}, (t, np.zeros_like(t)))
        self.load = Signal("csv", {"file": data.source, "column": load}, (t, data.column(load, "load"))) \
            if load else None
        self.human = Signal("csv", {"file": data.source, "column": human}, (t, data.column(human, "human input"))) \
            if human else zero
        outputs = tuple(outputs)
        if not outputs:
            raise InputError("no output columns to compare", "--columns")
        self.y = {c: data.column(c, "output") for c in outputs}
        self.Ts = settings(cfg)["Ts"]
        # the simulator needs every positive delay >= its step (it interpolates the stored history,
        # fourth-order accurate from one step on), so delays are fitted in [dt, hi]
        self.delay_floor = self.dt
        self.description = (f"{model.name} in the config {cfg.source}, simulated by strongarm's simulator (RK4, "
                            f"dt = {self.dt:g} s, from {initial}) driven by the recorded "
                            f"{load or 'no load'}{' and ' + human if human else ' (person passive)'}")

    def raw(self, p) -> dict:
        from .writeconfig import fitted_raw

        if self.model.name.startswith("tf:"):
            import copy

            raw = copy.deepcopy(self.cfg.raw)
            raw.pop("variants", None)
            raw["human"] = _tf_as_S_h(self.model, p)
            return raw
        return fitted_raw(_Values(self.model, p), self.cfg.raw)

    #: most RK4 sub-steps per recorded step a candidate may need (its fastest mode ``<= 0.5 MAX_SUBSTEPS / dt``)
    MAX_SUBSTEPS = 64

    def _refuse_stiff(self, sm) -> None:
        """Refuse (:class:`ModelError`) a candidate whose fastest delay-free mode would make the simulator
        sub-step more than :attr:`MAX_SUBSTEPS` times per sample: far from any fit of a recording at this
        step, and the simulator would allocate its whole sub-stepped grid (a 1e6 rad/s mode at 1 ms asks
        for terabytes before its own step limit is checked)."""
        from ..sim.engine import _fastest_mode, _Plant

        lam = _fastest_mode(_Plant(sm, self.human, self.load, None))
        if lam * self.dt > 0.5 * self.MAX_SUBSTEPS:
            raise ModelError(f"candidate's fastest mode {lam:.3g} rad/s needs more than {self.MAX_SUBSTEPS} RK4 "
                             f"sub-steps per sample of {self.dt:g} s", "--time-domain")

    def predict(self, p) -> dict:
        from ..config import LoadedConfig, validate
        from ..sim.engine import simulate
        from ..sim.run import config_model

        raw = self.raw(p)
        cfg = LoadedConfig(raw, validate(raw, self.cfg.source), self.cfg.source)
        sm = config_model(cfg, self.Ts)
        self._refuse_stiff(sm)
        res = simulate(sm, self.human, self.load, duration=self.duration, dt=self.dt, initial=self.initial)
        out = {}
        for c in self.y:
            if c not in res.signals:
                raise InputError(f"the simulator has no signal {c!r} to compare (signals: {', '.join(res.signals)})",
                                 "--columns")
            v = np.asarray(res.signals[c], float)
            if v.size != self.n:
                raise ModelError(f"the simulation has {v.size} samples, the recording {self.n}", "identify")
            out[c] = v
        return out


# ------------------------------------------------------------------ the refinement
def refine(result: FitResult, predictor, n_starts: int = 1, max_nfev: int | None = None, method: str = "dogbox",
           verbose: int = 0) -> FitResult:
    """The output-error fit of ``predictor``'s recording from ``result`` (the spectral fit); a new
    :class:`FitResult` with ``residual = "time"`` (see the module docstring).

    ``n_starts``: time-domain starts (the spectral solution first, run to convergence; the others
    the model's initial estimates with the lowest time-domain cost, run only when the first does not
    reproduce the recording to rounding error); ``max_nfev``: evaluation budget
    of the final polish (default ``100 (p + 1)``).
    """
    model, tr = result.model_obj, result.transform
    names = list(predictor.y)
    Y = np.concatenate([predictor.y[c] for c in names])
    sizes = [predictor.y[c].size for c in names]
    rms = np.array([max(float(np.sqrt(np.mean(predictor.y[c] ** 2))), 1e-300) for c in names])
    if not np.all(rms > 1e-300):
        raise InputError("an output column is all zero", "--columns")
    sig = rms.copy()

    def expand(s):
        return np.concatenate([np.full(k, v) for k, v in zip(sizes, s)])

    state = {"bad": None}
    y_max = max(float(np.abs(Y).max()), 1e-300)

    def sim(theta):
        try:
            with np.errstate(all="ignore"):
                out = predictor.predict(tr.to_p(theta))
            v = np.concatenate([out[c] for c in names])
        except StrongarmError:  # the block model or the config refuses these values
            return None
        # a simulation that diverges (an unstable candidate) is refused like a non-finite one
        return v if np.all(np.isfinite(v)) and float(np.abs(v).max()) <= 1e6 * y_max else None

    def make_fun(wv):
        def fun(theta):
            v = sim(theta)
            if v is None:
                if state["bad"] is None:
                    state["bad"] = 1e6 * math.sqrt(Y.size) * np.ones(Y.size)
                return state["bad"]
            return (v - Y) / wv
        return fun

    # the Jacobian: the predictor's own sensitivities where it has them (one simulation and one filter
    # per pole instead of one simulation per parameter), else forward differences
    analytic = bool(getattr(predictor, "has_sensitivities", False))

    def make_jac(wv):
        if not analytic:
            return "3-point"

        def jac(theta):
            p = tr.to_p(theta)
            try:
                with np.errstate(all="ignore"):
                    _, Jp = predictor.sensitivities(p)
            except StrongarmError:
                Jp = None
            if Jp is None:  # refused: the residual is the constant of a refused candidate there
                return np.zeros((Y.size, tr.free.size))
            Jt = np.concatenate([Jp[c] for c in names])[:, tr.free] * tr.dp_dtheta(theta)[None, :]
            if not np.all(np.isfinite(Jt)):
                raise ValueError("non-finite Jacobian")
            return Jt / wv[:, None]
        return jac

    floor = float(getattr(predictor, "delay_floor", 0.0))
    if floor > 0:  # the simulator needs every positive delay >= its step: fit those in [dt, hi]
        tr = copy.copy(tr)
        tr.lb = tr.lb.copy()
        for k, i in enumerate(tr.free):
            if model.params[i].domain == "delay":
                tr.lb[k] = floor
    theta0 = np.clip(result.theta, tr.lb, tr.ub)
    wv = expand(sig)
    fun, jac = make_fun(wv), make_jac(wv)
    start_note = None
    if sim(theta0) is None:  # e.g. an unstable spectral fit: the model's initial estimate that simulates best
        try:
            extra = model.starts(result.data, tr.p_fixed) if result.data is not None else []
        except StrongarmError:
            extra = []
        ok = []
        for c in extra:
            th = np.clip(tr.to_theta(c), tr.lb, tr.ub)
            if sim(th) is not None:
                ok.append((float(np.sum(fun(th) ** 2)), th))
        if not ok:
            raise InputError(f"the spectral fit of {model.name} does not simulate (non-finite, diverging or refused) "
                             "and neither does any initial estimate: the time-domain fit cannot start", "--time-domain")
        theta0 = min(ok, key=lambda c: c[0])[1]
        start_note = ("the spectral fit does not simulate (unstable or refused): the time-domain fit started from "
                      "the model's initial estimate that simulates best")
    # the spectral solution (and its copy with parameters on the bound 0 moved inside, so that their
    # gradient is seen) to convergence; with n_starts > 1, the model's own initial estimates on the
    # spectral data with the lowest time-domain cost too (a leakage-biased spectrum can put the spectral
    # fit in another basin), each with a short budget, the best polished
    budget = max_nfev or 100 * (tr.free.size + 1)
    kw = dict(method=method, bounds=(tr.lb, tr.ub), x_scale="jac", ftol=1e-12, xtol=1e-12, gtol=1e-12, verbose=verbose)
    floor_cost = 1e-24 * float(np.sum((Y / wv) ** 2))
    th_in = theta0.copy()
    for k, i in enumerate(tr.free):
        if model.params[i].domain == "nonneg" and th_in[k] <= 0:
            th_in[k] = 1e-3 * max(1.0, float(np.abs(result.p[tr.free]).max()))
    def solve(th, nfev):
        try:
            with np.errstate(all="ignore"):
                return least_squares(fun, th, jac=jac, max_nfev=nfev, **kw)
        except (ValueError, np.linalg.LinAlgError):  # a non-finite Jacobian along the way
            return None

    runs = []
    for th in (theta0, th_in) if np.any(th_in != theta0) else (theta0,):
        r = solve(th, budget)
        if r is not None:
            runs.append(r)
            if r.cost <= floor_cost:
                break
    if not runs:
        raise InputError(f"the time-domain fit of {model.name} failed from the spectral fit (non-finite "
                         "Jacobian)", "--time-domain")
    best = min(runs, key=lambda r: r.cost)
    if n_starts > 1 and best.cost > floor_cost and result.data is not None:
        try:
            extra = model.starts(result.data, tr.p_fixed)
        except StrongarmError:
            extra = []
        cands = [np.clip(tr.to_theta(c), tr.lb, tr.ub) for c in extra[: 3 * n_starts]]
        with np.errstate(all="ignore"):
            costs = [float(np.sum(fun(th) ** 2)) for th in cands]
        short = 10 * (tr.free.size + 1)
        more = []
        for i in [int(i) for i in np.argsort(costs)[: n_starts - 1]]:
            r = solve(cands[i], short)
            if r is not None:
                more.append(r)
        if more:
            cand = min(more, key=lambda r: r.cost)
            if cand.cost < best.cost:
                cand = solve(cand.x, budget) or cand
                best = min((best, cand), key=lambda r: r.cost)
            runs += more
    n_runs = len(runs)
    # re-weight by each channel's residual RMS and polish
    e = best.fun * wv
    res_rms = np.array([float(np.sqrt(np.mean(seg ** 2))) for seg in np.split(e, np.cumsum(sizes)[:-1])])
    exact = bool(np.all(res_rms <= 1e-9 * rms))
    if len(names) > 1 and not exact:
        sig = np.maximum(res_rms, 1e-12 * rms)
        wv = expand(sig)
        fun, jac = make_fun(wv), make_jac(wv)
        with np.errstate(all="ignore"):
            best = solve(best.x, budget) or least_squares(fun, best.x, jac=jac, max_nfev=1, **kw)
    notes = [f"time-domain output-error fit on {Y.size} samples ({', '.join(names)}) from the spectral fit: "
             + predictor.description + f" ({n_runs} start{'s' if n_runs > 1 else ''})"]
    if start_note:
        notes.append(start_note)
    if floor > 0 and any(model.params[i].domain == "delay" for i in tr.free):
        notes.append(f"delays fitted in [{floor:g} s, their bound]: the simulator takes delays of at least one of "
                     "its steps")
    if best.status == 0:
        notes.append(f"the time-domain fit stopped at its evaluation limit ({best.nfev}): it may not be converged")
    J = best.jac if not hasattr(best.jac, "toarray") else best.jac.toarray()
    params, corr, cov, cost, dof = intervals(model, tr, best.x, J, best.fun, False, notes)
    p = tr.to_p(best.x)
    out = predictor.predict(p)
    yh = np.concatenate([out[c] for c in names])
    wres = (yh - Y) / wv
    wh = whiteness(wres[: sizes[0]])
    if exact or cost <= 1e-20 * float(np.sum((Y / wv) ** 2)):
        notes.append("the simulation reproduces the recording to rounding error (noise-free data?): the intervals "
                     "and the whiteness test say nothing")
    elif not wh.white:
        notes.append(f"the time-domain residual is not white (Ljung-Box p = {wh.p_value:.2g}): coloured noise or a "
                     "model error; the intervals assume white noise and are too narrow")
    notes.append("weights: 1 / RMS of each output's residual; covariance scaled by the residual variance")
    data = result.data
    H_fit = model.response(p, data.w) if data is not None else None
    free_names = [model.names[i] for i in tr.free]
    return replace(
        result, parameters=params, free=free_names, correlation=np.nan_to_num(corr), cost=cost, dof=dof,
        sigma="scaled", residual="time", whiteness=wh,
        vaf_pct=vaf_pct(data.H, H_fit, result.weights) if data is not None else result.vaf_pct,
        nrmse=nrmse(data.H, H_fit, result.weights) if data is not None else result.nrmse,
        n_samples=int(sizes[0]), notes=_spectral_notes(result) + notes, profile=None, H_fit=H_fit, p=p,
        theta=best.x, cov_theta=cov,
        time_vaf_pct=vaf_pct(Y, yh), time_nrmse=nrmse(Y, yh),
    )


def _spectral_notes(result) -> list:
    """The spectral fit's notes without those describing its intervals (the Jacobian's or the
    profile's), which the time-domain intervals replace."""
    prof = set(result.profile.notes) if getattr(result, "profile", None) is not None else set()
    return [n for n in without_interval_notes(result.notes) if n not in prof]
