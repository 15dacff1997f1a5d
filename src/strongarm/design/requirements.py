"""Hard requirements a design must meet for every person of the uncertainty set.

Each requirement is a small dataclass with ``evaluate(design, person) -> margin``
(``margin >= 0``: it holds; the size says by how much, in the units of
``unit``) and ``method``, how a single evaluation is checked:

``exact``
    an eigenvalue / root computation that decides the property for that person
    (closed-loop poles, crossing frequencies of the delay equation);
``sufficient``
    a condition that implies the property but is not implied by it (small gain);
``sampled``
    a finite sample stands for a continuum (a simulated manoeuvre).

Over a *box* of people the certificate labels every requirement ``sampled``
(the adversary visits finitely many people) unless a proof covers the box.

Every margin reuses the analyses of :mod:`strongarm.analysis` -- nothing is
re-derived here:

* :class:`Stability`: spectral abscissa of :func:`strongarm.analysis.exact.stability`
  (polynomial roots; spectral rightmost roots with delays), ``margin =
  -max Re(s_i) - sigma_min`` less the stability tolerance ``STABILITY_TOL max(1, |s_i|)``;
* :class:`DelayMargin`: equal reflex delays ``d1 = d2 = d`` up to ``D``, the
  critical delay of :func:`strongarm.analysis.delays.single_delay` (Gadi et al.
  eqs 24-34), ``margin = d_crit - D`` (s);
* :class:`DelayBox`: every ``(d1, d2)`` in ``[0, D1] x [0, D2]``, the crossing
  curves of :func:`strongarm.analysis.delays.two_delay_map` (Gadi et al. eqs
  35-47), ``margin = lambda - 1`` with ``lambda`` the factor by which the box can
  be scaled about the origin before it meets a crossing curve,
  ``lambda = min over the curves of max(d1/D1, d2/D2)``, found on each curve's own
  parametrisation by root-finding and bounded minimisation (:func:`box_scale`);
* :class:`Sampled`: the loop with the controller at the device rate,
  :func:`strongarm.analysis.sampled.sampled_stability`, ``margin = 1 - max|z|``;
* :class:`SmallGain`: Part I eqs 29-36, :func:`strongarm.analysis.small_gain.small_gain`,
  ``margin = 1 - sup_w LHS/RHS`` (``-1`` when its premise fails);
* :class:`Limits`: the config's manoeuvre simulated
  (:func:`strongarm.sim.run.simulate_config`): peak of ``|command|`` and of its
  rate against ``[simulation.limits]``, ``margin = min(1 - peak/limit)``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..analysis.delays import MAX_MAP_POINTS
from ..errors import AnalysisError, ConfigError, ModelError, NotSupportedError, StrongarmError

__all__ = [
    "Requirement",
    "Stability",
    "DelayMargin",
    "DelayBox",
    "Sampled",
    "SmallGain",
    "Limits",
    "AmplificationFloor",
    "REFUSED",
    "box_scale",
]

#: The margin given to a (design, person) an analysis refuses (extreme values): infeasible.
REFUSED = -1e9

_ERRORS = (StrongarmError, np.linalg.LinAlgError, ArithmeticError)


@dataclass
class Requirement:
    """Base: ``name``, ``method``, ``unit``, ``tolerance`` (of one evaluation) and
    ``scale`` (a typical size of the margin, to weigh violations in the search)."""

    builder: object = field(repr=False)
    name: str = ""
    method: str = "exact"
    unit: str = ""
    tolerance: float = 0.0
    scale: float = 1.0
    refused: int = 0

    def _margin(self, design: dict, person: dict) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def evaluate(self, design: dict, person: dict) -> float:
        """The margin for one person (``>= 0``: holds); :data:`REFUSED` when the analysis
        refuses the pair (counted in ``refused``)."""

        def f():
            try:
                m = float(self._margin(design, person))
            except _ERRORS:
                self.refused += 1
                return REFUSED
            return m if not math.isnan(m) else REFUSED

        return self.builder.memo(self.name, design, person, f)

    def check(self, design: dict, person: dict) -> None:
        """Raise a one-line error now if the requirement cannot apply to this config."""
        self._margin(design, person)

    def describe(self) -> str:
        return self.name


@dataclass
class Stability(Requirement):
    """Exact stability with spectral abscissa at most ``-sigma_min`` (1/s)."""

    sigma_min: float = 0.0
    name: str = "stability"
    unit: str = "1/s"

    def __post_init__(self):
        from ..analysis.exact import STABILITY_TOL

        self.tolerance = STABILITY_TOL
        if self.sigma_min:
            self.name = f"stability (abscissa <= -{self.sigma_min:g} 1/s)"

    def _margin(self, design, person):
        from ..analysis.exact import STABILITY_TOL, stability

        st = stability(self.builder.system(design, person))
        p = np.asarray(st.poles, complex)
        if p.size == 0:
            return 1e6
        m = -float(np.max(p.real + STABILITY_TOL * np.maximum(1.0, np.abs(p)))) - self.sigma_min
        if self.sigma_min == 0.0 and (m > 0) != bool(st.stable):  # the analysis' verdict decides the sign
            m = max(abs(m), 1e-300) * (1 if st.stable else -1)
        return m

    def describe(self):
        return ("exact stability" + (f", spectral abscissa <= -{self.sigma_min:g} 1/s" if self.sigma_min else "")
                + " (roots of Delta; spectral rightmost roots when delays are non-zero)")


def _delay_names(system) -> list[str]:
    return sorted(system.force_characteristic.delay_names_used())


@dataclass
class DelayMargin(Requirement):
    """Stable for equal reflex delays ``d1 = d2 = d`` for every ``d`` in ``[0, D]`` (s)."""

    D: float = 0.0
    name: str = "delay margin"
    unit: str = "s"

    def __post_init__(self):
        self.name = f"delay margin (equal delays up to {self.D:g} s)"
        self.scale = max(self.D, 1e-6)
        self.tolerance = 1e-10

    def _margin(self, design, person):
        from ..analysis.delays import single_delay

        system = self.builder.system(design, person)
        names = _delay_names(system)
        if not names:
            raise NotSupportedError("the model has no reflex delays, so a delay margin does not apply", "--delay-margin")
        r = single_delay(system.force_characteristic, {n: 1 for n in names})
        if not r.stable_at_zero:
            return -self.D - self.scale
        if r.critical_delay_s is None:  # stable for every delay
            return 10.0 * self.scale
        return float(r.critical_delay_s) - self.D

    def critical(self, design, person):
        from ..analysis.delays import single_delay

        system = self.builder.system(design, person)
        return single_delay(system.force_characteristic, {n: 1 for n in _delay_names(system)})

    def describe(self):
        return (f"stable for equal delays d1 = d2 = d, 0 <= d <= {self.D:g} s (critical delay from the exact crossing "
                "frequencies of the delay equation)")


#: Tolerance of the delay-box margin (box scale, dimensionless): what :func:`box_scale` meets.
BOX_SCALE_TOL = 1e-9


def box_scale(m, D1: float, D2: float, xtol: float = 1e-12) -> tuple[float, tuple | None]:
    """``lambda = min over the crossing curves of max(d1/D1, d2/D2)`` and where it is attained.

    The box ``[0, lambda D1] x [0, lambda D2]`` is the largest scaled copy of
    ``[0, D1] x [0, D2]`` that no stability crossing curve of the map ``m``
    (:func:`strongarm.analysis.delays.two_delay_map`, Gadi et al. eqs 35-47) enters.
    Along a curve ``g(t) = max(f1(t), f2(t))``, ``f_i = d_i(t)/D_i`` on the curve's
    branch parameter ``t`` (:meth:`CrossingCurve.at_parameter`); its minimum is an
    end of the curve, a point where ``f1 = f2`` (a kink of ``g``) or a smooth local
    minimum of the larger ratio.  Hence, between the polyline's points:

    * every sign change of ``f1 - f2`` is a root found by Brent's method
      (``brentq``) to ``xtol`` (relative) in ``t``;
    * around every local minimum of ``g`` on the points (the curve's ends
      included) ``g`` is minimised by bounded Brent (``minimize_scalar``) on the
      bracket of the neighbouring points, to ``xtol`` in ``t``;

    and the smallest of these and of the points themselves is ``lambda``
    (:data:`BOX_SCALE_TOL` in ``lambda``; a minimum narrower than the spacing of
    the points with no local minimum of the points beside it would be missed).
    ``inf`` and None when no curve lies in the map's box.

    Returns
    -------
    lambda : float
    point : (d1, d2, w) or None
        The delays (s) and crossing frequency (rad/s) where ``lambda`` is attained.
    """
    from scipy.optimize import brentq, minimize_scalar

    best, where = math.inf, None

    def consider(val, pt):
        nonlocal best, where
        if math.isfinite(val) and val < best:
            best, where = float(val), tuple(float(x) for x in pt)

    for c in m.curves:
        pts = np.asarray(c.points, float)
        if not len(pts):
            continue
        f1, f2 = pts[:, 0] / D1, pts[:, 1] / D2
        g = np.maximum(f1, f2)
        k = int(np.argmin(g))
        consider(g[k], pts[k])
        if not c._trace or len(pts) < 2:
            continue
        tq = np.asarray(c._trace[3], float)

        def at(t, c=c):
            a, b, w = c.at_parameter(float(t))
            return float(a) / D1, float(b) / D2, (float(a), float(b), float(w))

        def gap(t):
            a, b, _ = at(t)
            return a - b

        def big(t):
            a, b, _ = at(t)
            v = max(a, b)
            return v if math.isfinite(v) else math.inf

        h = f1 - f2
        for i in np.nonzero(h[:-1] * h[1:] < 0)[0]:  # f1 = f2 between two points: a kink of g
            lo, hi = float(tq[i]), float(tq[i + 1])
            try:
                t = brentq(gap, lo, hi, xtol=xtol * max(1.0, abs(lo), abs(hi)), rtol=4 * np.finfo(float).eps)
            except (ValueError, FloatingPointError):  # not finite or no sign change at the exact curve
                continue
            a, b, pt = at(t)
            consider(max(a, b), pt)
        n = len(g)
        for i in range(n):  # local minima of g on the points, the ends included
            if (i > 0 and g[i] > g[i - 1]) or (i < n - 1 and g[i] > g[i + 1]):
                continue
            lo, hi = float(tq[max(i - 1, 0)]), float(tq[min(i + 1, n - 1)])
            if not hi > lo:
                continue
            try:
                r = minimize_scalar(big, bounds=(lo, hi), method="bounded",
                                    options={"xatol": xtol * max(1.0, abs(lo), abs(hi))})
            except FloatingPointError:
                continue
            a, b, pt = at(r.x)
            consider(max(a, b), pt)
    return best, where


@dataclass
class DelayBox(Requirement):
    """Stable for every ``(d1, d2)`` in ``[0, D1] x [0, D2]`` (s)."""

    D1: float = 0.0
    D2: float = 0.0
    points_per_curve: int = 300
    #: the most points one map may trace (the map's own bound by default); a person whose map
    #: would trace more is refused (counted in ``refused``), the nominal one by :meth:`check`
    max_points: int = MAX_MAP_POINTS
    name: str = "delay box"
    unit: str = "(box scale) - 1"

    def __post_init__(self):
        self.name = f"delay box ([0, {self.D1:g}] x [0, {self.D2:g}] s)"
        self.tolerance = BOX_SCALE_TOL

    def _margin(self, design, person):
        return self.scale_of(design, person)[0] - 1.0

    def scale_of(self, design, person) -> tuple[float, tuple | None]:
        """``(lambda, (d1, d2, w))`` of :func:`box_scale` (``lambda`` capped at 2, the reach of the
        map; 0 and None when the origin itself is unstable)."""
        from ..analysis.delays import two_delay_map

        system = self.builder.system(design, person)
        names = _delay_names(system)
        if len(names) != 2:
            raise NotSupportedError(f"the model has {len(names)} reflex delay(s); a delay box needs two (d1, d2)",
                                    "--delay-box")
        reach = 2.0
        try:
            m = two_delay_map(system.force_characteristic, tuple(names), reach * self.D1, reach * self.D2,
                              self.points_per_curve, region=False, max_points=self.max_points)
        except ModelError as e:
            if e.field != "d1_max":
                raise
            raise ModelError(f"{e.message} (the map to twice the box, which the margin needs)", "--delay-box") from None
        if not m.stable_at_origin:
            return 0.0, None
        lam, where = box_scale(m, self.D1, self.D2)
        return (lam, where) if lam < reach else (reach, None)

    def describe(self):
        return (f"stable for every (d1, d2) in [0, {self.D1:g}] x [0, {self.D2:g}] s: the box scaled about the origin "
                f"until it meets a stability crossing curve (exact curves, traced at {self.points_per_curve} points "
                "each; the scale refined between them on each curve's parametrisation by Brent's method, where "
                f"d1/D1 = d2/D2 and at local minima, to {BOX_SCALE_TOL:g}; capped at 2)")


@dataclass
class Sampled(Requirement):
    """The sampled-data loop (controller at ``rate_hz``) is stable: ``max |z| < 1``; with
    ``sigma_min`` > 0 (``--abscissa``, 1/s) ``max |z| <= exp(-sigma_min / rate_hz)``, the sampled
    image of a spectral abscissa at most ``-sigma_min`` (``z = exp(s Ts)``)."""

    rate_hz: float = 1000.0
    discretization: str = "zoh"
    prewarp_rad_s: float | None = None
    computation_delay: bool = False
    sigma_min: float = 0.0
    name: str = "sampled loop"
    unit: str = "1 - max|z|"

    def __post_init__(self):
        self.name = f"sampled loop ({self.rate_hz:g} Hz, {self.discretization}" + (
            ", one-sample computation delay" if self.computation_delay else "") + (
            f", |z| <= exp(-{self.sigma_min:g}/{self.rate_hz:g}))" if self.sigma_min else ")")
        if self.sigma_min:
            self.unit = "exp(-sigma Ts) - max|z|"
        self.scale = 1e-3
        self.tolerance = 1e-12

    def _margin(self, design, person):
        from ..analysis.sampled import sampled_stability

        # only the verdict and |z| are needed: the command factor's stable range (margins=True) costs a
        # hundred eigenvalue problems more, of the lifted loop's hundreds of states when there are delays
        try:
            r = sampled_stability(self.builder.system(design, person), 1.0 / self.rate_hz, self.discretization,
                                  self.prewarp_rad_s, self.computation_delay, margins=False)
        except AnalysisError as e:  # the sample time is the design's --rate
            if e.field != "Ts":
                raise
            raise AnalysisError(e.message, "--rate") from None
        if self.sigma_min:
            return math.exp(-self.sigma_min / self.rate_hz) - float(r.spectral_radius)
        m = 1.0 - float(r.spectral_radius)
        if (m > 0) != bool(r.stable):  # the analysis' verdict (|z| < 1 - 1e-12) decides the sign
            m = max(abs(m), 1e-300) * (1 if r.stable else -1)
        return m

    def describe(self):
        return (f"the loop with the controller discretised ({self.discretization}) at {self.rate_hz:g} Hz is stable: "
                "eigenvalues of the discrete closed loop inside the unit circle"
                + (f", within |z| <= exp(-{self.sigma_min:g} Ts) (the abscissa margin of --abscissa)"
                   if self.sigma_min else ""))


@dataclass
class SmallGain(Requirement):
    """Part I's small-gain condition (eqs 29-36) holds."""

    name: str = "small gain"
    method: str = "sufficient"
    unit: str = "1 - sup LHS/RHS"

    def _margin(self, design, person):
        from ..analysis.small_gain import small_gain

        r = small_gain(self.builder.system(design, person))
        if not r.premise_holds:
            return -1.0
        return 1.0 - float(r.worst_ratio) if math.isfinite(r.worst_ratio) else -1.0

    def describe(self):
        return "small-gain condition (Part I eqs 29-36), a sufficient condition for stability, on a frequency grid"


@dataclass
class Limits(Requirement):
    """During the config's manoeuvre the command's peak and rate stay inside ``[simulation.limits]``."""

    name: str = "command limits"
    method: str = "sampled"
    unit: str = "1 - peak/limit"

    def __post_init__(self):
        L = self.builder.cfg.model.simulation.limits
        if L.command_min is None and L.command_max is None and L.rate_max is None:
            raise ConfigError("the config's [simulation.limits] sets no command_min, command_max or rate_max",
                              "--limits")
        self.tolerance = self.builder.cfg.model.simulation.dt

    def _margin(self, design, person):
        from ..sim.run import simulate_config

        cfg = self.builder.config(design, person)
        L = cfg.model.simulation.limits
        # simulate without the saturation so the peak that the limits would clip is seen
        raw_free = _without_limits(cfg)
        run = simulate_config(raw_free)
        t = np.asarray(run.result.t)
        u = run.result.signals.get(run.model.command)
        if u is None:
            raise NotSupportedError(f"the simulation does not record the command {run.model.command}", "--limits")
        u = np.asarray(u, float)
        ms = []
        if L.command_max is not None:
            ms.append(1.0 - float(np.max(u)) / L.command_max if L.command_max > 0 else L.command_max - float(np.max(u)))
        if L.command_min is not None:
            ms.append(1.0 - float(np.min(u)) / L.command_min if L.command_min < 0 else float(np.min(u)) - L.command_min)
        if L.rate_max is not None and len(t) > 1:
            rate = np.max(np.abs(np.diff(u) / np.diff(t)))
            ms.append(1.0 - float(rate) / L.rate_max)
        return min(ms)

    def describe(self):
        return "command peak and rate within [simulation.limits] during the config's manoeuvre (simulated)"


@dataclass
class AmplificationFloor(Requirement):
    """Static ``|f_en/f_eh|`` at least ``A`` (for maximising a margin at a fixed amplification)."""

    A: float = 1.0
    name: str = "amplification"
    unit: str = "|f_en/f_eh| / A - 1"

    def __post_init__(self):
        self.name = f"amplification (static |f_en/f_eh| >= {self.A:g})"
        self.tolerance = 1e-12

    def _margin(self, design, person):
        from ..analysis.amplification import static_amplification

        return static_amplification(self.builder.system(design, person)) / self.A - 1.0

    def describe(self):
        return f"static amplification |f_en/f_eh| at least {self.A:g} (the DC limit of the closed-loop force ratio)"


def _without_limits(cfg):
    import copy

    from ..config import LoadedConfig, validate

    raw = copy.deepcopy(cfg.raw)
    sim = raw.get("simulation", {})
    sim.pop("limits", None)
    return LoadedConfig(raw, validate(raw, cfg.source), cfg.source, cfg.variant, cfg.sets)
