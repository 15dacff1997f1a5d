"""The models strongarm identifies: each a function ``p -> H(j w)`` with named parameters.

Every parameter carries the config key of its block (``human.I_m1`` is
``I_m1``), its unit and its domain, read from the config schema: a field that
must be ``> 0`` is fitted in log space, one that must be ``>= 0`` linearly
with the bound 0, a delay linearly in ``[0, delay_max]``.

Models (``--model``):

``human.impedance``
    ``S_h = I s^2 + B s + K`` (Part I eq. 43), optionally ``exp(-s delay)``;
    evaluated with :func:`strongarm.models.human.impedance`.  Config:
    ``human = {type = "impedance", S_h = {num = [I, B, K], delay = ...}}``.
``human.flesh_muscle``
    ``1/S_h = 1/I_m1 + 1/(gamma s^2 + phi s + kappa)`` (Part II eqs 7-9),
    evaluated with :func:`strongarm.models.human.flesh_muscle`.
``human.servo_reflex``
    The servo-reflex arm of Gadi et al. eqs 3-7 with its reflex delays ``d1, d2``
    as exact ``exp(-j w d)``.  Eliminating ``theta_h`` from eqs 3-7 with
    ``theta_vd = 0`` gives ``S_h = 1 / (1/E + la^2 / M)``,
    ``M = J s^2 + B s + K (1 + Gp e^{-s d1} + Gv s e^{-s d2})``; this closed
    form and its analytic Jacobian are what the fit evaluates (a thousand
    times per fit), and every fit checks it against the project's block model
    (:func:`strongarm.models.human.servo_reflex`, solved by its diagram) at
    the start and at the solution.  Only ``J/la^2, B/la^2, K/la^2`` appear, so
    the arm length ``la`` must be fixed (measured).
``actuator``
    ``G_p = (K_q/D_m) / (s^2/omega_e^2 + 2 zeta_e s/omega_e + 1)`` (Part II
    eq. A5), evaluated with :class:`strongarm.models.extender.HydraulicActuator`;
    data ``v_e / i`` in (rad/s)/A.
``actuator.G_d``
    The disturbance (load) path of the same actuator, ``G_d = (K_p/D_m^2)
    (tau_d s + 1) / (same denominator)`` (Part II eq. 2, App. A), data
    ``v_e / (f l)`` in (rad/s)/(lbf in): fits ``Kp_over_Dm2, tau_d, omega_e,
    zeta_e``.  The config holds ``tau_d`` as ``V_t / (4 beta_e K_p)``: ``--into``
    writes ``V_t = 4 beta_e Kp_over_Dm2 D_m^2 tau_d`` with the config's
    ``beta_e`` and ``D_m`` (only ``V_t / beta_e`` is identifiable).
``primary_loop``, ``primary_loop.S_en``
    The closed primary loop ``G_e`` (or ``S_en``) of a config's extender
    (:func:`~strongarm.models.extender.velocity_loop` or
    :func:`~strongarm.models.extender.position_loop`), with the loop gains of
    the config and the actuator's ``Kq_over_Dm, omega_e, zeta_e`` fitted.
``tf:NZ/NP``
    A black-box ``(b_0 s^NZ + ... + b_NZ) / (s^NP + a_1 s^(NP-1) + ... + a_NP)``
    with an optional delay; fitted in the scaled variable ``s / w0``
    (``w0`` the geometric mean of the band) and reported in ``s``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np

from ..errors import InputError, ModelError
from .data import FrequencyData

__all__ = ["Param", "Model", "make_model", "MODEL_NAMES", "parse_tf_order", "DEFAULT_DELAY_MAX"]

MODEL_NAMES = ("human.impedance", "human.flesh_muscle", "human.servo_reflex", "actuator", "actuator.G_d", "primary_loop",
               "primary_loop.S_en", "tf:NZ/NP")

#: default upper bound of a fitted delay, s (human reflex delays are 20-100 ms)
DEFAULT_DELAY_MAX = 0.2


@dataclass(frozen=True)
class Param:
    """One model parameter.

    Attributes
    ----------
    name : str
        The config key in its block (``I_m1``, ``d1``, ``Kq_over_Dm``), or ``num[i]``/``den[i]``/``delay``.
    unit : str
    domain : str
        ``"pos"`` (> 0, fitted as ``log p``), ``"nonneg"`` (>= 0), ``"delay"`` (in ``[0, hi]``) or ``"real"``.
    hi : float
        Upper bound (``inf`` unless a delay).
    """

    name: str
    unit: str
    domain: str
    hi: float = math.inf
    description: str = ""


@dataclass(frozen=True, eq=False)
class Model:
    """A parametric frequency-response model.

    Attributes
    ----------
    name : str
        The ``--model`` name.
    block : str
        The config table the parameters belong to (``human``, ``extender.actuator``), or ``""``.
    params : tuple of Param
    response : callable
        ``response(p, w) -> H`` (complex, shape of ``w``) for the full parameter vector ``p``.
    jacobian : callable or None
        ``jacobian(p, w) -> dH/dp`` (complex, ``(len(w), len(p))``); None: finite differences.
    starts : callable
        ``starts(data, p_fixed) -> list of p``: initial points (``p_fixed`` has the fixed
        values and NaN for free parameters).
    reference : callable or None
        The project's block model, ``reference(p, w) -> H``, when ``response`` is a closed form
        of it (checked by the fit).
    scale : numpy.ndarray
        Reported value = ``scale * p`` (the ``tf`` model is fitted in ``s / w0``).
    equation : str
        The seed equation the model implements.
    required_fixed : dict
        Parameters that must be fixed, with the reason.
    """

    name: str
    block: str
    params: tuple
    response: Callable
    starts: Callable
    jacobian: Callable | None = None
    reference: Callable | None = None
    scale: np.ndarray | None = None
    equation: str = ""
    required_fixed: dict = field(default_factory=dict)
    options: dict = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.params]

    def index(self, name: str) -> int:
        if name not in self.names:
            raise InputError(f"model {self.name} has no parameter {name!r}; parameters: {', '.join(self.names)}",
                             "--fix")
        return self.names.index(name)


# --------------------------------------------------------------- helpers
def _lstsq(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least squares ``A x ~ b`` (complex rows split into real ones; columns equilibrated)."""
    ok = np.all(np.isfinite(A), axis=1) & np.isfinite(b)
    if ok.sum() < A.shape[1]:
        return np.zeros(A.shape[1])
    A, b = A[ok], b[ok]
    Ar = np.vstack([A.real, A.imag])
    br = np.concatenate([b.real, b.imag])
    scale = np.linalg.norm(Ar, axis=0)
    scale[scale == 0] = 1.0
    x = np.linalg.lstsq(Ar / scale, br, rcond=None)[0] / scale
    return x


def _lstsq_fast(A: np.ndarray, b: np.ndarray) -> np.ndarray:
    """:func:`_lstsq` by the normal equations of the equilibrated columns (for start estimates only)."""
    Ar = np.vstack([A.real, A.imag])
    br = np.concatenate([b.real, b.imag])
    sc = np.linalg.norm(Ar, axis=0)
    sc[sc == 0] = 1.0
    An = Ar / sc
    try:
        return np.linalg.solve(An.T @ An, An.T @ br) / sc
    except np.linalg.LinAlgError:
        return _lstsq(A, b)


def _fill(p_fixed: np.ndarray, values: np.ndarray) -> np.ndarray:
    out = np.array(p_fixed, float)
    free = np.isnan(out)
    out[free] = np.asarray(values, float)[free]
    return out


def _positive(v, floor):
    return np.where(np.isfinite(v) & (v > floor), v, floor)


def _delay_grid(hi: float, w: np.ndarray, n_max: int = 24) -> np.ndarray:
    """Start delays: spaced at most ``pi / (2 w_max)`` apart where that fits in ``n_max`` points."""
    step = max(math.pi / (2 * float(w.max())), hi / (n_max - 1))
    return np.arange(0.0, hi + 0.5 * step, step)


# ------------------------------------------------------------ human models
def _human_impedance(delay: bool, delay_max: float) -> Model:
    from ..lti import TF
    from ..models import human as Hm

    params = [Param("I", "force s^2/rad", "nonneg", description="inertia (S_h.num[0])"),
              Param("B", "force s/rad", "nonneg", description="damping (S_h.num[1])"),
              Param("K", "force/rad", "nonneg", description="stiffness (S_h.num[2])")]
    if delay:
        params.append(Param("delay", "s", "delay", delay_max, "pure delay of S_h (S_h.delay)"))

    def response(p, w):
        h = Hm.impedance(TF([p[0], p[1], p[2]]), p[3] if delay else 0.0)
        return h.S_h.freqresp(w, h.delays)

    def jac(p, w):
        s = 1j * w
        e = np.exp(-s * p[3]) if delay else 1.0
        cols = [s**2 * e, s * e, np.ones_like(s) * e]
        if delay:
            cols.append(-s * (p[0] * s**2 + p[1] * s + p[2]) * e)
        return np.column_stack(cols)

    def starts(data: FrequencyData, p_fixed):
        w, H = data.w, data.H
        s = 1j * w
        out = []
        delays = _delay_grid(delay_max, w) if delay and np.isnan(p_fixed[3]) else [p_fixed[3] if delay else 0.0]
        A = np.column_stack([s**2, s, np.ones_like(s)])
        wt = 1.0 / np.maximum(np.abs(H), 1e-300)
        for d in delays:
            x = _lstsq(A * wt[:, None], H * np.exp(s * d) * wt)
            x = np.maximum(x, 0.0)
            out.append(_fill(p_fixed, np.r_[x, d] if delay else x))
        return out

    return Model("human.impedance", "human", tuple(params), response, starts, jacobian=jac,
                 equation="Part I eq. 43 (S_h = I s^2 + B s + K)", options={"delay": delay})


def _human_flesh_muscle() -> Model:
    from ..models import human as Hm

    params = (Param("I_m1", "lbf/rad", "pos", description="flesh impedance"),
              Param("gamma", "lbf/(rad/s^2)", "nonneg", description="muscle inertia"),
              Param("phi", "lbf/(rad/s)", "nonneg", description="muscle damping"),
              Param("kappa", "lbf/rad", "nonneg", description="muscle stiffness"))

    def response(p, w):
        return Hm.flesh_muscle(p[0], p[1], p[2], p[3]).S_h.freqresp(w)

    def jac(p, w):
        s = 1j * w
        I2 = p[1] * s**2 + p[2] * s + p[3]
        S = 1.0 / (1.0 / p[0] + 1.0 / I2)
        dS_dI1 = S**2 / p[0] ** 2
        dS_dI2 = S**2 / I2**2
        return np.column_stack([dS_dI1, dS_dI2 * s**2, dS_dI2 * s, dS_dI2])

    def starts(data: FrequencyData, p_fixed):
        w, H = data.w, data.H
        s = 1j * w
        out = []
        top = float(np.abs(H[-3:]).max())
        I1s = [p_fixed[0]] if not np.isnan(p_fixed[0]) else [top * f for f in (1.05, 2.0, 5.0, 20.0)]
        for I1 in I1s:
            with np.errstate(divide="ignore", invalid="ignore"):
                I2 = 1.0 / (1.0 / H - 1.0 / I1)
            ok = np.isfinite(I2)
            if ok.sum() < 3:
                continue
            wt = 1.0 / np.abs(I2[ok])
            A = np.column_stack([s[ok] ** 2, s[ok], np.ones(ok.sum())])
            x = _lstsq(A * wt[:, None], I2[ok] * wt)
            # a negative estimate becomes a small positive one (a zero muscle impedance has no response)
            wm = float(np.sqrt(w[0] * w[-1]))
            mid = float(np.median(np.abs(I2[ok])))
            x = np.maximum(x, [1e-3 * mid / wm**2, 1e-3 * mid / wm, 0.0])
            out.append(_fill(p_fixed, np.r_[I1, x]))
        wm = float(np.sqrt(w[0] * w[-1]))
        mid = float(np.median(np.abs(H)))
        out.append(_fill(p_fixed, np.array([top * 2, 0.5 * mid / wm**2, 0.5 * mid / wm, 0.0])))
        return out

    return Model("human.flesh_muscle", "human", params, response, starts, jacobian=jac,
                 equation="Part II eqs 7-9 (1/S_h = 1/I_m1 + 1/(gamma s^2 + phi s + kappa))")


def servo_reflex_response(p, w):
    """``S_h`` of the servo-reflex arm at ``j w`` (closed form of Gadi et al. eqs 3-7, see the module docstring).

    ``p = (J, B, K, Gp, Gv, E, la, d1, d2)`` in SI units.
    """
    J, B, K, Gp, Gv, E, la, d1, d2 = p
    s = 1j * np.asarray(w, float)
    M = J * s**2 + B * s + K * (1.0 + Gp * np.exp(-s * d1) + Gv * s * np.exp(-s * d2))
    return 1.0 / (1.0 / E + la**2 / M)


def _servo_jac(p, w):
    J, B, K, Gp, Gv, E, la, d1, d2 = p
    s = 1j * np.asarray(w, float)
    e1, e2 = np.exp(-s * d1), np.exp(-s * d2)
    M = J * s**2 + B * s + K * (1.0 + Gp * e1 + Gv * s * e2)
    S = 1.0 / (1.0 / E + la**2 / M)
    dM = S**2 * la**2 / M**2  # dS/dM
    return np.column_stack([
        dM * s**2, dM * s, dM * (1.0 + Gp * e1 + Gv * s * e2), dM * K * e1, dM * K * s * e2,
        S**2 / E**2, -S**2 * 2 * la / M, dM * (-s * K * Gp * e1), dM * (-s**2 * K * Gv * e2),
    ])


def _servo_reference(p, w):
    from ..models import human as Hm

    h = Hm.servo_reflex(*p)
    return h.S_h.freqresp(w, h.delays)


def _human_servo_reflex(delay_max: float) -> Model:
    params = (Param("J", "kg m^2", "pos", description="arm inertia"),
              Param("B", "N m s/rad", "nonneg", description="arm viscous friction"),
              Param("K", "N m/rad", "nonneg", description="muscle stiffness"),
              Param("Gp", "1", "nonneg", description="position reflex gain"),
              Param("Gv", "s", "nonneg", description="velocity reflex gain"),
              Param("E", "N/m", "pos", description="flesh stiffness"),
              Param("la", "m", "pos", description="arm length"),
              Param("d1", "s", "delay", delay_max, "position reflex delay"),
              Param("d2", "s", "delay", delay_max, "velocity reflex delay"))

    def starts(data: FrequencyData, p_fixed):
        """Variable projection over the delays.

        For given ``(d1, d2)``, with ``V = [s^2, s, 1, e^{-s d1}, s e^{-s d2}]`` and
        ``x = (J, B, K, K Gp, K Gv)``: ``S_h = E V x / (V x + la^2 E)``, a ratio of two
        combinations of the columns of ``V`` (``N = V a``, ``D = V b``, ``b_0 = 1``) found by
        Sanathanan-Koerner iterations; then ``E = a.b / b.b`` (over the columns other than the
        constant), ``J = la^2 E / (b_2 - a_2 / E)`` and ``x = J a / E``.  A 9 x 9 grid of delays
        (on at most 60 bins) and a Nelder-Mead refinement of the best grid points on this
        profile give the starts.
        """
        from scipy.optimize import minimize

        sub = np.unique(np.linspace(0, data.n_bins - 1, min(60, data.n_bins)).round().astype(int))
        w, H = data.w[sub], data.H[sub]
        s = 1j * w
        la = p_fixed[6]
        wt = 1.0 / np.maximum(np.abs(H), 1e-300)
        free = [np.isnan(p_fixed[7]), np.isnan(p_fixed[8])]
        idx = [0, 1, 3, 4]

        def estimate(d1, d2):
            V = np.column_stack([s**2, s, np.ones_like(s), np.exp(-s * d1), s * np.exp(-s * d2)])
            g = 1.0 / np.maximum(np.abs(H * V[:, 0]), 1e-300)
            for _ in range(3):
                z = _lstsq_fast(np.column_stack([V, -H[:, None] * V[:, 1:]]) * g[:, None], H * V[:, 0] * g)
                a, b = z[:5], np.r_[1.0, z[5:]]
                g = 1.0 / np.maximum(np.abs(V @ b), 1e-300)
            E = float(np.dot(a[idx], b[idx]) / np.dot(b[idx], b[idx])) if np.isnan(p_fixed[5]) else p_fixed[5]
            if not (E > 0 and np.isfinite(E)):
                E = float(np.abs(H[-1]))
            den = b[2] - a[2] / E
            J = la**2 * E / den if den > 0 else 1e-3
            J, B, K, KGp, KGv = J * a / E
            if not np.all(np.isfinite([J, B, K, KGp, KGv])):
                return np.inf, None
            J = max(J, 1e-9)
            K = max(K, 1e-3 * max(abs(KGp), abs(KGv), 1e-6))  # K <= 0: keep the reflex gains finite
            p = _fill(p_fixed, np.array([J, max(B, 0), K, max(KGp / K, 0), max(KGv / K, 0), E, la, d1, d2]))
            with np.errstate(all="ignore"):
                r = (servo_reflex_response(p, w) - H) * wt
            c = float(np.vdot(r, r).real)
            return (c, p) if np.isfinite(c) else (np.inf, None)

        g1 = np.linspace(0.0, delay_max, 9) if free[0] else [p_fixed[7]]
        g2 = np.linspace(0.0, delay_max, 9) if free[1] else [p_fixed[8]]
        grid = sorted(((estimate(a, b)[0], a, b) for a in g1 for b in g2), key=lambda c: c[0])

        def unpack(z, a, b):
            it = iter(np.clip(z, 0.0, delay_max))
            return (float(next(it)) if free[0] else a), (float(next(it)) if free[1] else b)

        cands = []
        for c0, a, b in grid[:3]:
            if not np.isfinite(c0):
                continue
            if any(free):
                x0 = np.array([v for v, f in zip((a, b), free) if f])
                simplex = np.vstack([x0] + [x0 + delay_max / 32 * e for e in np.eye(x0.size)])
                res = minimize(lambda z: estimate(*unpack(z, a, b))[0], x0, method="Nelder-Mead",
                               options=dict(xatol=1e-7, fatol=1e-14 * max(c0, 1e-300), maxfev=150,
                                            initial_simplex=simplex))
                a, b = unpack(res.x, a, b)
            c, p = estimate(a, b)
            if p is not None:
                cands.append((c, p))
        cands.sort(key=lambda c: c[0])
        return [c[1] for c in cands]

    return Model("human.servo_reflex", "human", params, servo_reflex_response, starts, jacobian=_servo_jac,
                 reference=_servo_reference, equation="Gadi et al. eqs 3-7 (McIntyre & Bizzi servo model)",
                 required_fixed={"la": "only J/la^2, B/la^2 and K/la^2 appear in S_h, so the arm length cannot be "
                                       "identified from it; give --fix la=VALUE (m) or --into a config that has it"})


# ------------------------------------------------------------- actuator
def _actuator_params():
    return (Param("Kq_over_Dm", "(rad/s)/A", "pos", description="flow gain over displacement"),
            Param("omega_e", "rad/s", "pos", description="hydraulic natural frequency"),
            Param("zeta_e", "1", "pos", description="hydraulic damping ratio"))


def _second_order_starts(data: FrequencyData, p_fixed, gain_index=0):
    w, H = data.w, data.H
    K0 = float(np.abs(H[0]))
    ph = np.unwrap(np.angle(H))
    ph = ph - 2 * np.pi * np.round(ph[0] / (2 * np.pi))
    cross = np.flatnonzero((ph[:-1] > -np.pi / 2) & (ph[1:] <= -np.pi / 2))
    wn = float(w[cross[0]]) if cross.size else float(np.sqrt(w[0] * w[-1]))
    out = []
    for z in (0.2, 0.5, 1.0):
        for f in (1.0, 0.5, 2.0):
            out.append(_fill(p_fixed, np.array([K0, wn * f, z])))
    return out


def _actuator() -> Model:
    from ..models.extender import HydraulicActuator

    def act(p):
        return HydraulicActuator(Kq_over_Dm=p[0], omega_e=p[1], zeta_e=p[2], Kp_over_Dm2=1.0, tau_d=0.0,
                                 l_eh=1.0, l_en=1.0)

    def response(p, w):
        return act(p).G_p().freqresp(w)

    def jac(p, w):
        s = 1j * w
        K, wn, z = p
        D = s**2 / wn**2 + 2 * z * s / wn + 1.0
        G = K / D
        dD_dw = -2 * s**2 / wn**3 - 2 * z * s / wn**2
        return np.column_stack([1.0 / D, -G / D * dD_dw, -G / D * (2 * s / wn)])

    return Model("actuator", "extender.actuator", _actuator_params(), response, _second_order_starts, jacobian=jac,
                 equation="Part II eq. A5 (G_p = (K_q/D_m)/(s^2/omega_e^2 + 2 zeta_e s/omega_e + 1))")


def _actuator_G_d() -> Model:
    from ..models.extender import HydraulicActuator

    params = (Param("Kp_over_Dm2", "(rad/s)/(lbf in)", "pos", description="pressure gain over displacement squared"),
              Param("tau_d", "s", "pos", description="time constant of the zero, V_t / (4 beta_e K_p)"),
              Param("omega_e", "rad/s", "pos", description="hydraulic natural frequency"),
              Param("zeta_e", "1", "pos", description="hydraulic damping ratio"))

    def response(p, w):
        act = HydraulicActuator(Kq_over_Dm=1.0, omega_e=p[2], zeta_e=p[3], Kp_over_Dm2=p[0], tau_d=p[1], l_eh=1.0,
                                l_en=1.0)
        return act.G_d().freqresp(w)

    def jac(p, w):
        s = 1j * w
        K, tau, wn, z = p
        D = s**2 / wn**2 + 2 * z * s / wn + 1.0
        N = K * (tau * s + 1.0)
        G = N / D
        dD_dw = -2 * s**2 / wn**3 - 2 * z * s / wn**2
        return np.column_stack([(tau * s + 1.0) / D, K * s / D, -G / D * dD_dw, -G / D * (2 * s / wn)])

    def starts(data: FrequencyData, p_fixed):
        base = _second_order_starts(data, np.r_[p_fixed[0], p_fixed[2:]])
        out = []
        wn_mid = float(np.sqrt(data.w[0] * data.w[-1]))
        for b in base[:6]:
            for tau in (0.1 / wn_mid, 1.0 / wn_mid, 10.0 / wn_mid):
                out.append(_fill(p_fixed, np.array([b[0], tau, b[1], b[2]])))
        return out

    return Model("actuator.G_d", "extender.actuator", params, response, starts, jacobian=jac,
                 equation="Part II eq. 2 / App. A: G_d = (K_p/D_m^2)(tau_d s + 1)/(s^2/omega_e^2 + 2 zeta_e s/omega_e + 1), "
                          "tau_d = V_t/(4 beta_e K_p)")


def _primary_loop(cfg, channel: str) -> Model:
    from ..models import extender as X

    if cfg is None:
        raise InputError("the primary loop's gains come from a config: give --into CONFIG", "--model")
    m = cfg.model
    if m.model != "extender" or m.extender.type not in ("velocity_pd", "position_pd"):
        raise InputError("needs an extender config with a velocity_pd or position_pd loop", "--into")
    a = m.extender.actuator
    if a.form == "fitted":
        base = X.HydraulicActuator.fitted(**a.model_dump(exclude={"form"}))
    else:
        base = X.HydraulicActuator.physical(**a.model_dump(exclude={"form"}))
    loop = m.extender.loop.model_dump()
    close = X.velocity_loop if m.extender.type == "velocity_pd" else X.position_loop
    col = {"G_e": "G_e", "S_en": "S_en"}[channel]

    def response(p, w):
        act = X.HydraulicActuator(Kq_over_Dm=p[0], omega_e=p[1], zeta_e=p[2], Kp_over_Dm2=base.Kp_over_Dm2,
                                  tau_d=base.tau_d, l_eh=base.l_eh, l_en=base.l_en)
        return getattr(close(act, **loop), col)[0, 0].freqresp(w)

    def starts(data, p_fixed):
        p0 = _fill(p_fixed, np.array([base.Kq_over_Dm, base.omega_e, base.zeta_e]))
        out = [p0]
        for f in (0.5, 2.0):
            out.append(_fill(p_fixed, np.array([base.Kq_over_Dm * f, base.omega_e / f, base.zeta_e])))
        return out

    name = "primary_loop" if channel == "G_e" else "primary_loop.S_en"
    eq = "Part II eqs 3-5 / Fig. 3" if m.extender.type == "velocity_pd" else "Part I eqs 39-41 / Fig. 9"
    return Model(name, "extender.actuator", _actuator_params(), response, starts,
                 equation=f"{eq}: the closed primary loop {col} with the config's loop gains",
                 options={"channel": col})


# ------------------------------------------------------------- black box
def parse_tf_order(text: str) -> tuple[int, int]:
    """``"tf:2/4"`` -> ``(2, 4)`` (zeros, poles)."""
    body = text[3:]
    nz, sep, npl = body.partition("/")
    try:
        nz, npl = int(nz), int(npl)
    except ValueError:
        raise InputError(f"expected tf:NZ/NP with integers (e.g. tf:1/3), got {text!r}", "--model") from None
    if not sep or nz < 0 or npl < 1 or nz > npl + 2 or npl > 12:
        raise InputError(f"expected tf:NZ/NP with 0 <= NZ <= NP + 2 and 1 <= NP <= 12, got {text!r}", "--model")
    return nz, npl


def sk_fit(w, H, wt, nz: int, npl: int, w0: float, iters: int = 12):
    """Sanathanan-Koerner iterations for ``N(sigma)/D(sigma)`` (``sigma = s/w0``, ``D`` monic).

    Returns ``(b, a)``: ``b`` highest power first (``nz + 1``), ``a`` the ``npl``
    non-leading denominator coefficients.
    """
    sg = 1j * np.asarray(w) / w0
    Vn = np.column_stack([sg ** (nz - i) for i in range(nz + 1)])
    Vd = np.column_stack([sg ** (npl - i) for i in range(1, npl + 1)])
    lead = sg**npl
    Dprev = np.ones_like(sg)
    b = np.zeros(nz + 1)
    a = np.zeros(npl)
    for _ in range(iters):
        g = wt / np.abs(Dprev)
        A = np.column_stack([Vn, -H[:, None] * Vd]) * g[:, None]
        rhs = H * lead * g
        x = _lstsq(A, rhs)
        b, a = x[: nz + 1], x[nz + 1:]
        Dnew = lead + Vd @ a
        if np.allclose(Dnew, Dprev, rtol=1e-10, atol=0):
            break
        Dprev = np.where(np.abs(Dnew) > 0, Dnew, 1e-300)
    return b, a


def _tf_model(nz: int, npl: int, delay: bool, delay_max: float, w0: float) -> Model:
    params = [Param(f"num[{i}]", f"output/input s^{nz - i - npl}", "real", description="numerator coefficient")
              for i in range(nz + 1)]
    params += [Param(f"den[{i}]", f"s^-{i}", "real", description="denominator coefficient (den[0] = 1)")
               for i in range(1, npl + 1)]
    if delay:
        params.append(Param("delay", "s", "delay", delay_max, "pure delay"))
    nb = nz + 1
    scale = np.r_[[w0 ** (npl - nz + i) for i in range(nz + 1)], [w0**i for i in range(1, npl + 1)]]
    if delay:
        scale = np.r_[scale, 1.0]

    def parts(p, w):
        sg = 1j * np.asarray(w, float) / w0
        N = np.polyval(p[:nb], sg)
        D = np.polyval(np.r_[1.0, p[nb:nb + npl]], sg)
        e = np.exp(-1j * np.asarray(w, float) * p[-1]) if delay else 1.0
        return sg, N, D, e

    def response(p, w):
        sg, N, D, e = parts(p, w)
        return N / D * e

    def jac(p, w):
        sg, N, D, e = parts(p, w)
        cols = [sg ** (nz - i) / D * e for i in range(nb)]
        cols += [-N / D**2 * sg ** (npl - i) * e for i in range(1, npl + 1)]
        if delay:
            cols.append(-1j * np.asarray(w, float) * N / D * e)
        return np.column_stack(cols)

    def starts(data: FrequencyData, p_fixed):
        w, H = data.w, data.H
        wt = 1.0 / np.maximum(np.abs(H), 1e-300) if data.std is None else 1.0 / data.std
        ds = _delay_grid(delay_max, w) if delay else [0.0]
        if delay and not np.isnan(p_fixed[-1]):
            ds = [p_fixed[-1]]
        cands = []
        for d in ds:
            Hd = H * np.exp(1j * w * d)
            b, a = sk_fit(w, Hd, wt, nz, npl, w0)
            p = np.r_[b, a, d] if delay else np.r_[b, a]
            p = _fill(p_fixed, p)
            r = (response(p, w) - H) * wt
            cands.append((float(np.vdot(r, r).real), p))
        cands.sort(key=lambda c: c[0])
        return [c[1] for c in cands[:4]]

    return Model(f"tf:{nz}/{npl}", "", tuple(params), response, starts, jacobian=jac, scale=scale,
                 equation="black-box rational transfer function" + (" with a delay" if delay else ""),
                 options={"nz": nz, "np": npl, "delay": delay, "w0": w0})


# ------------------------------------------------------------- factory
def make_model(name: str, data: FrequencyData | None = None, delay: bool = False,
               delay_max: float = DEFAULT_DELAY_MAX, cfg=None) -> Model:
    """The :class:`Model` called ``name`` (see :data:`MODEL_NAMES`).

    ``delay`` adds a fitted delay to ``human.impedance`` and ``tf:`` models;
    ``delay_max`` (s) bounds every fitted delay; ``cfg`` is the config of
    ``primary_loop``; ``data`` sets the scaling of ``tf:`` models.
    """
    if not (delay_max > 0 and math.isfinite(delay_max)):
        raise InputError(f"must be > 0, got {delay_max}", "--delay-max")
    if name == "human.impedance":
        return _human_impedance(delay, delay_max)
    if delay and not name.startswith("tf:"):
        raise InputError(f"--delay applies to human.impedance and tf: models; {name} has its own delays "
                         "or none", "--delay")
    if name == "human.flesh_muscle":
        return _human_flesh_muscle()
    if name == "human.servo_reflex":
        return _human_servo_reflex(delay_max)
    if name == "actuator":
        return _actuator()
    if name == "actuator.G_d":
        return _actuator_G_d()
    if name in ("primary_loop", "primary_loop.S_en"):
        return _primary_loop(cfg, "G_e" if name == "primary_loop" else "S_en")
    if name.startswith("tf:"):
        nz, npl = parse_tf_order(name)
        w0 = float(np.sqrt(data.w[0] * data.w[-1])) if data is not None else 1.0
        return _tf_model(nz, npl, delay, delay_max, w0)
    raise InputError(f"unknown model {name!r}; known: {', '.join(MODEL_NAMES)}", "--model")


def check_reference(model: Model, p, w, rtol: float = 1e-9) -> None:
    """Raise :class:`ModelError` if ``model.response`` and its block-model reference differ at ``p``."""
    if model.reference is None:
        return
    a = model.response(p, w)
    b = model.reference(p, w)
    err = float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))
    if not err <= rtol:
        raise ModelError(f"the closed form of {model.name} differs from the block model by {err:.3g} "
                         "(relative); please report", "identify")
