"""What the design maximises: the worst case over the set of an amplification figure.

:class:`Static`
    ``|f_en / f_eh|`` at DC (Part II eqs 14-15; for a force augmenting device
    driven by its load, Gadi et al. Fig. 8), from
    :func:`strongarm.analysis.amplification.static_amplification`.
:class:`Band`
    The smallest ``|f_en / f_eh|(j w)`` over ``0 <= w <= w_b`` (rad/s): the
    ratio of :func:`strongarm.analysis.amplification.amplification` on a
    log-spaced grid with DC added, its smallest point refined by a bounded
    scalar minimisation (so a dip narrower than the grid spacing is located,
    but one between two grid points that both lie above it can be missed --
    said in the notes).
:class:`DelayMarginObjective`
    The other way round (a fixed amplification, see
    :class:`strongarm.design.requirements.AmplificationFloor`): the equal-delay
    critical delay ``d_crit`` (s) of :func:`strongarm.analysis.delays.single_delay`,
    capped at ``cap_s`` when the system is stable for every delay.
:class:`LoadShare`
    The share of a held load the device carries, ``1 - |f_eh / f_ext|`` at DC
    (the person's share ``|f_eh / f_ext|`` is computed by
    :func:`~strongarm.analysis.amplification.amplification`, never taken as
    ``1/K_A``); needs ``excitation = "f_ext"``.

``value(design, person)`` is the figure for one person; the search maximises
its minimum over the people.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ConfigError, StrongarmError

__all__ = ["Objective", "Static", "Band", "LoadShare", "DelayMarginObjective", "parse_objective"]


@dataclass
class Objective:
    builder: object = field(repr=False)
    kind: str = ""
    unit: str = ""
    notes: list = field(default_factory=list)
    method: str = "exact"

    def _value(self, design, person) -> float:  # pragma: no cover - abstract
        raise NotImplementedError

    def value(self, design: dict, person: dict) -> float:
        """The figure for one person; ``0`` when the analysis refuses the pair."""

        def f():
            try:
                v = float(self._value(design, person))
            except (StrongarmError, np.linalg.LinAlgError, ArithmeticError):
                return 0.0
            return v if math.isfinite(v) else 0.0

        return self.builder.memo("objective:" + self.kind, design, person, f)

    def check(self, design: dict, person: dict) -> None:
        """Refuse an objective that is zero (or undefined) for the config's environment."""
        v = self._value(design, person)
        if not (math.isfinite(v) and v > 0):
            raise ConfigError(f"the objective is {v:g} for this config (nothing to maximise): "
                              + self.zero_hint(), "--objective")

    def zero_hint(self) -> str:
        return ("f_en = 0 in a free environment; use a constrained environment (e.g. --variant constrained) "
                "or a held load (excitation = \"f_ext\")")


@dataclass
class Static(Objective):
    kind: str = "static"
    unit: str = "|f_en/f_eh| at DC"

    def _value(self, design, person):
        from ..analysis.amplification import static_amplification

        return static_amplification(self.builder.system(design, person))


@dataclass
class Band(Objective):
    w_b: float = 1.0
    points: int = 80
    kind: str = "band"
    unit: str = "min |f_en/f_eh| on [0, w_b]"
    method: str = "sampled"

    def __post_init__(self):
        self.kind = f"band:{self.w_b:g}"
        self.notes = [f"band objective: |f_en/f_eh| on {self.points} log-spaced frequencies in [{self.w_b * 1e-3:g}, "
                      f"{self.w_b:g}] rad/s and DC, the smallest refined by bounded minimisation"]

    def _value(self, design, person):
        from scipy.optimize import minimize_scalar

        from ..analysis.amplification import amplification

        system = self.builder.system(design, person)
        w = np.logspace(math.log10(self.w_b) - 3, math.log10(self.w_b), self.points)
        a = amplification(system, omega=w)
        r = np.asarray(a.ratio, float)
        best = min(float(a.static), float(np.min(r)))
        i = int(np.argmin(r))
        if 0 < i < len(w) - 1 or i == len(w) - 1:
            lo, hi = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
            if hi > lo:
                res = minimize_scalar(lambda x: float(np.abs(amplification(system, omega=[x]).ratio[0])),
                                      bounds=(lo, hi), method="bounded", options={"xatol": 1e-9 * hi})
                best = min(best, float(res.fun))
        return best


@dataclass
class LoadShare(Objective):
    kind: str = "load_share"
    unit: str = "share of the held load carried by the device"

    def _value(self, design, person):
        from ..analysis.amplification import amplification

        system = self.builder.system(design, person)
        a = amplification(system, omega=[1.0], excitation="f_ext")
        if a.load_share is None:
            raise ConfigError("needs a held load (excitation = \"f_ext\")", "--objective")
        return 1.0 - float(a.load_share)

    def zero_hint(self):
        return "the device carries no share of the load"


@dataclass
class DelayMarginObjective(Objective):
    cap_s: float = 10.0
    kind: str = "delay_margin"
    unit: str = "s (equal-delay critical delay)"

    def _value(self, design, person):
        from ..analysis.delays import single_delay

        system = self.builder.system(design, person)
        names = sorted(system.force_characteristic.delay_names_used())
        if not names:
            raise ConfigError("the model has no reflex delays, so there is no delay margin to maximise", "--objective")
        r = single_delay(system.force_characteristic, {n: 1 for n in names})
        if not r.stable_at_zero:
            return 0.0
        return self.cap_s if r.critical_delay_s is None else min(self.cap_s, float(r.critical_delay_s))

    def zero_hint(self):
        return "the configured design is not stable at zero delay"


def parse_objective(text: str, builder) -> Objective:
    """``static``, ``band:W`` (W in rad/s), ``load_share`` or ``delay_margin``."""
    t = (text or "static").strip()
    if t == "delay_margin":
        return DelayMarginObjective(builder)
    if t == "static":
        return Static(builder)
    if t == "load_share":
        return LoadShare(builder)
    if t.startswith("band:"):
        try:
            w = float(t[5:])
        except ValueError:
            raise ConfigError(f"band:W needs a number W (rad/s), got {t[5:]!r}", "--objective") from None
        if not (w > 0 and math.isfinite(w)):
            raise ConfigError(f"band:W needs W > 0 (rad/s), got {w:g}", "--objective")
        return Band(builder, w_b=w)
    raise ConfigError(f"expected static, band:W, load_share or delay_margin, got {t!r}", "--objective")
