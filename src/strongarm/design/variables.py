"""Design variables: config keys the designer may move, each with bounds.

``--tune compensator.Kh=1:200`` names a scalar numeric config key (the same
dotted paths ``--set`` takes, :func:`strongarm.config.get_path`) and its search
interval; ``compensator.H1.poles[0]`` / ``.zeros[0]`` (one index) names a real pole
or zero of a transfer-function compensator given by ``zeros``/``poles``/``gain`` --
a fixed-order compensator -- and a pole's bounds must lie in the open left
half-plane (``hi < 0``) so the compensator itself is stable.  The interval must lie inside the key's domain as the config schema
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
_RANGE = re.compile(rf"^\s*([A-Za-z_][\w.]*(?:\[\d+\])?)\s*=\s*({_NUM})\s*:\s*({_NUM})\s*$")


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
        Searched in log scale (bounds of one sign spanning at least a decade: gains, or the
        real poles of a compensator, ``-2000:-50``).
    """

    key: str
    lo: float
    hi: float
    log: bool = False

    def _t(self, v: float) -> float:
        # log scale: log v for positive bounds, -log(-v) for negative ones (both increasing in v)
        return math.log(v) if self.lo > 0 else -math.log(-v)

    def to_unit(self, v: float) -> float:
        """Value -> ``[0, 1]`` search coordinate."""
        if self.log:
            return (self._t(v) - self._t(self.lo)) / (self._t(self.hi) - self._t(self.lo))
        return (v - self.lo) / (self.hi - self.lo)

    def from_unit(self, u: float) -> float:
        """``[0, 1]`` search coordinate -> value (clipped to the bounds)."""
        u = min(1.0, max(0.0, float(u)))
        if u == 0.0 or u == 1.0:  # the bounds themselves, exactly
            return self.lo if u == 0.0 else self.hi
        if self.log:
            t = self._t(self.lo) + u * (self._t(self.hi) - self._t(self.lo))
            v = math.exp(t) if self.lo > 0 else -math.exp(-t)
            return float(min(self.hi, max(self.lo, v)))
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
    from ..config import get_path, join_path, split_path

    try:
        parts = split_path(key)
    except ConfigError as e:
        raise ConfigError(e.message, field) from None
    index = parts[-1] if isinstance(parts[-1], int) else None
    base = join_path(parts[:-1]) if index is not None else key
    if index is None:
        try:
            dlo, dhi, lo_open = param_domain(cfg, key)
        except ConfigError as e:
            raise ConfigError(e.message, field) from None
    else:  # a real zero or pole of a zeros/poles/gain transfer function
        leaf = base.rsplit(".", 1)[-1]
        try:
            v = get_path(cfg.raw, key)
        except ConfigError as e:
            raise ConfigError(e.message, field) from None
        if leaf not in ("zeros", "poles") or isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError("an indexed key must name a real entry of a transfer function's zeros or poles", field)
        # a pole stays in the open left half-plane, so the compensator itself is stable
        dlo, dhi, lo_open = (-math.inf, 0.0, True) if leaf == "poles" else (-math.inf, math.inf, True)
        if leaf == "poles" and hi >= 0:
            raise ConfigError(f"a pole must stay in the open left half-plane (hi < 0), got hi = {hi:g}", field)
    if lo < dlo or (lo == dlo and lo_open) or hi > dhi:
        raise ConfigError(f"the bounds [{lo:g}, {hi:g}] leave the parameter's domain {domain_text(dlo, dhi, lo_open)}", field)
    for v in (lo, hi):  # the schema must accept the value (an integer key, a cross-field rule)
        try:
            _with(cfg, key, float(v))
        except ConfigError as e:
            raise ConfigError(f"cannot take {v:g}: {e}", field) from None
    log = lo > 0 and hi / lo >= 10.0
    if lo < 0 and hi < 0 and hi / lo <= 0.1:  # negative poles spanning decades: log of |value|
        log = True
    return Variable(key, lo, hi, log)


def _with(cfg, key: str, value: float) -> None:
    import copy

    from ..config import apply_override, validate

    raw = copy.deepcopy(cfg.raw)
    apply_override(raw, key, value)
    validate(raw, cfg.source)


def encode(variables, design: dict) -> np.ndarray:
    """Design ``{key: value}`` -> unit coordinates."""
    return np.array([v.to_unit(design[v.key]) for v in variables], float)


def decode(variables, u) -> dict:
    """Unit coordinates -> design ``{key: value}``."""
    return {v.key: v.from_unit(x) for v, x in zip(variables, np.atleast_1d(u))}
