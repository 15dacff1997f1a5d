"""Design variables: config keys the designer may move, each with bounds.

``--tune compensator.Kh=1:200`` names a scalar numeric config key (the same
dotted paths ``--set`` takes, :func:`strongarm.config.get_path`) and its search
interval.  The interval must lie inside the key's domain as the config schema
states it (:func:`strongarm.config.param_domain`: a gain ``>= 0``, a mass ``> 0``).
A positive interval spanning a decade or more is searched in ``log`` scale
(the compensator gains of the seed papers span 1e-4..1e3); otherwise linearly.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Variable", "parse_tune", "encode", "decode"]

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE = re.compile(rf"^\s*([A-Za-z_][\w.]*)\s*=\s*({_NUM})\s*:\s*({_NUM})\s*$")


@dataclass(frozen=True)
class Variable:
    """One design variable.

    Attributes
    ----------
    key : str
        Dotted config path (``compensator.Kh``, ``controller.KA``).
    lo, hi : float
        Search bounds, in the key's own units (``lo < hi``).
    log : bool
        Searched in ``log10`` (positive bounds spanning at least a decade).
    """

    key: str
    lo: float
    hi: float
    log: bool = False

    def to_unit(self, v: float) -> float:
        """Value -> ``[0, 1]`` search coordinate."""
        if self.log:
            return (math.log(v) - math.log(self.lo)) / (math.log(self.hi) - math.log(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        """``[0, 1]`` search coordinate -> value (clipped to the bounds)."""
        u = min(1.0, max(0.0, float(u)))
        if self.log:
            return float(min(self.hi, max(self.lo, math.exp(math.log(self.lo) + u * (math.log(self.hi) - math.log(self.lo))))))
        return float(self.lo + u * (self.hi - self.lo))


def parse_tune(text: str, cfg, option: str = "--tune") -> Variable:
    """``"controller.KA=1:300"`` -> :class:`Variable`, checked against the config.

    Raises :class:`~strongarm.errors.ConfigError` naming ``--tune KEY`` when the key is
    unknown or not a scalar model parameter, the bounds are not ``lo < hi``, or they
    leave the key's domain.
    """
    from ..config import domain_text, param_domain

    m = _RANGE.match(text)
    if not m:
        raise ConfigError(f"expected KEY=LO:HI, got {text!r}", option)
    key, lo, hi = m.group(1), float(m.group(2)), float(m.group(3))
    field = f"{option} {key}"
    if not (math.isfinite(lo) and math.isfinite(hi)) or not lo < hi:
        raise ConfigError(f"the bounds must be finite with lo < hi, got {lo:g}:{hi:g}", field)
    try:
        dlo, dhi, lo_open = param_domain(cfg, key)
    except ConfigError as e:
        raise ConfigError(e.message, field) from None
    if lo < dlo or (lo == dlo and lo_open) or hi > dhi:
        raise ConfigError(f"the bounds [{lo:g}, {hi:g}] leave the parameter's domain {domain_text(dlo, dhi, lo_open)}", field)
    for v in (lo, hi):  # the schema must accept the value (an integer key, a cross-field rule)
        try:
            cfg.with_value(key, float(v))
        except ConfigError as e:
            raise ConfigError(f"cannot take {v:g}: {e}", field) from None
    log = lo > 0 and hi / lo >= 10.0
    return Variable(key, lo, hi, log)


def encode(variables, design: dict) -> np.ndarray:
    """Design ``{key: value}`` -> unit coordinates."""
    return np.array([v.to_unit(design[v.key]) for v in variables], float)


def decode(variables, u) -> dict:
    """Unit coordinates -> design ``{key: value}``."""
    return {v.key: v.from_unit(x) for v, x in zip(variables, np.atleast_1d(u))}
