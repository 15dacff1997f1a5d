"""Design variables: config keys the designer may move, each with bounds.

``--tune compensator.Kh=1:200`` names a scalar numeric config key (the same
dotted paths ``--set`` takes, :func:`strongarm.config.get_path`) and its search
interval; ``compensator.H1.poles[0]`` / ``.zeros[0]`` (one index) names a real pole
or zero of a transfer-function compensator given by ``zeros``/``poles``/``gain`` --
a fixed-order compensator -- and a pole's bounds must lie in the open left
half-plane (``hi < 0``) so the compensator itself is stable.

A complex conjugate pair ``p, conj(p)`` (written ``[re, im]`` and ``[re, -im]`` in
the config) is tuned through the entry with ``im > 0``, ``compensator.H1.poles[0]``,
by one or two of its *pair coordinates* (the key ends in one of them):

* ``.wn`` (rad/s) and ``.zeta`` (1): ``p = -zeta wn + j wn sqrt(1 - zeta^2)``, the
  factor ``s^2 + 2 zeta wn s + wn^2`` of the denominator (numerator for zeros);
* ``.re`` and ``.im`` (rad/s): ``p = re + j im``.

Both entries of the pair are written, so the pair stays conjugate and the
transfer function real.  A pole pair keeps ``wn > 0``, ``0 < zeta < 1`` (or
``re < 0``, ``im > 0``): the open left half-plane, so the compensator itself is
stable, and complex (``zeta = 1`` would make it two real poles, tuned as two
indexed real entries).  A zero pair may lie anywhere off the real axis
(``-1 < zeta < 1``).  A pair is tuned by ``wn``/``zeta`` or by ``re``/``im``, not
by a mix of the two; a coordinate not tuned keeps its configured value.

The interval must lie inside the key's domain as the config schema
states it (:func:`strongarm.config.param_domain`: a gain ``>= 0``, a mass ``> 0``).
A positive interval spanning a decade or more is searched in ``log`` scale
(the compensator gains of the seed papers span 1e-4..1e3); otherwise linearly.

An unknown key is refused with the config loader's own suggestion of the
nearest allowed key (:func:`unknown_key_message`).
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Variable", "parse_tune", "encode", "decode", "apply_design", "configured_value", "unknown_key_message",
           "key_error", "PAIR_COORDINATES"]

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_RANGE = re.compile(rf"^\s*([A-Za-z_][\w.]*(?:\[\d+\](?:\.[A-Za-z_]\w*)?)?)\s*=\s*({_NUM})\s*:\s*({_NUM})\s*$")
#: ``compensator.H1.poles[0].wn``: a pair coordinate of the complex entry ``poles[0]``.
_PAIR = re.compile(r"^(?P<base>.*\.(?P<leaf>zeros|poles))\[(?P<index>\d+)\]\.(?P<coord>[A-Za-z_]\w*)$")
#: The coordinates a complex pair is tuned by (two parametrisations: never mixed on one pair).
PAIR_COORDINATES = {"wn": "polar", "zeta": "polar", "re": "cartesian", "im": "cartesian"}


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


def unknown_key_message(cfg, key: str) -> str | None:
    """The config loader's message for the first part of ``key`` the config lacks, or None.

    The part is added to a copy of the config and validated, so the message is the
    loader's own (:func:`strongarm.config.validate`: ``unknown key (did you mean
    'KA'?)``, from the schema table the part would go in, union tags followed); a part
    the schema allows but the config leaves unset is said to be unset.  None when
    every part exists (the problem is another: an index out of range, a value where a
    table should be).
    """
    import copy

    from ..config import join_path, split_path, validate

    try:
        parts = split_path(key)
    except ConfigError:
        return None
    node = cfg.raw
    for i, p in enumerate(parts):
        if isinstance(p, int):
            if not isinstance(node, list) or p >= len(node):
                return None
            node = node[p]
            continue
        if not isinstance(node, dict):
            return None
        if p in node:
            node = node[p]
            continue
        raw = copy.deepcopy(cfg.raw)
        parent = raw
        for q in parts[:i]:
            parent = parent[q]
        parent[p] = 0.0
        where = join_path(parts[: i + 1])
        try:
            validate(raw, cfg.source)
        except ConfigError as e:
            if e.message.startswith("unknown key"):
                return e.message if where == key else e.message.replace("unknown key", f"unknown key {where}", 1)
        return f"{where} is not set in the config (give it a value in the file or with --set first)"
    return None


def key_error(cfg, key: str, e: ConfigError, field: str) -> ConfigError:
    """``e`` (raised looking ``key`` up in ``cfg``) for the option ``field`` (``--tune KEY``),
    with the config loader's suggestion of the nearest allowed key when the key is unknown."""
    msg = unknown_key_message(cfg, key) if e.message.startswith("unknown key") else None
    return ConfigError(msg or e.message, field)


def parse_tune(text: str, cfg, option: str = "--tune") -> Variable:
    """``"controller.KA=1:300"`` -> :class:`Variable`, checked against the config.

    Raises :class:`~strongarm.errors.ConfigError` naming ``--tune KEY`` when the key is
    unknown (with the nearest allowed key, :func:`unknown_key_message`) or not a scalar
    model parameter or a pair coordinate, the bounds are not ``lo < hi``, or they leave
    the key's domain.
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
    pm = _PAIR.match(key)
    index = parts[-1] if isinstance(parts[-1], int) else None
    base = join_path(parts[:-1]) if index is not None else key
    if pm is not None:
        dlo, dhi, lo_open = _pair_domain(cfg, pm, lo, hi, field)
    elif index is None:
        try:
            dlo, dhi, lo_open = param_domain(cfg, key)
        except ConfigError as e:
            raise key_error(cfg, key, e, field) from None
    else:  # a real zero or pole of a zeros/poles/gain transfer function
        leaf = base.rsplit(".", 1)[-1]
        try:
            v = get_path(cfg.raw, key)
        except ConfigError as e:
            raise key_error(cfg, key, e, field) from None
        if leaf in ("zeros", "poles") and isinstance(v, list):
            raise ConfigError(f"is a complex pair [re, im]: tune it by {key}.wn and {key}.zeta (or .re and .im)", field)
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


# ------------------------------------------------------------ complex pairs
def _pairing(entries: list) -> dict:
    """``{i: j}`` for every complex entry ``i`` with ``im > 0`` of a zeros/poles list and its
    conjugate ``j`` (``[re, -im]``, matched in order, to 1e-9 relative)."""
    used: set = set()
    out = {}
    for i, z in enumerate(entries):
        if not isinstance(z, list) or len(z) != 2 or not z[1] > 0:
            continue
        tol = 1e-9 * max(1.0, math.hypot(z[0], z[1]))
        for j, w in enumerate(entries):
            if (j not in used and isinstance(w, list) and len(w) == 2 and w[1] < 0
                    and abs(w[0] - z[0]) <= tol and abs(w[1] + z[1]) <= tol):
                used.add(j)
                out[i] = j
                break
    return out


def _pair_entries(raw: dict, base: str, index: int, field: str) -> tuple[list, int, int]:
    """The zeros/poles list at ``base``, the pair's entry ``index`` (``im > 0``) and its conjugate's index."""
    from ..config import get_path

    entries = get_path(raw, base)
    if not isinstance(entries, list):
        raise ConfigError(f"{base} is not a list of zeros or poles", field)
    if index >= len(entries):
        raise ConfigError(f"index {index} is out of range: {base} has {len(entries)} entries", field)
    z = entries[index]
    if not isinstance(z, list):
        raise ConfigError(f"{base}[{index}] is a real entry ({z:g}): tune it as {base}[{index}]=LO:HI", field)
    pairs = _pairing(entries)
    if z[1] < 0:
        mate = next((i for i, j in pairs.items() if j == index), None)
        name = f"{base}[{mate}]" if mate is not None else "its entry with im > 0"
        raise ConfigError(f"name a complex pair by its entry with the positive imaginary part: {name}", field)
    if index not in pairs:
        raise ConfigError(f"{base}[{index}] = [{z[0]:g}, {z[1]:g}] has no conjugate [{z[0]:g}, {-z[1]:g}] in {base}",
                          field)
    return entries, index, pairs[index]


def _pair_domain(cfg, pm, lo: float, hi: float, field: str) -> tuple[float, float, bool]:
    """Check a pair coordinate's key and bounds; the domain ``(lo, hi, lo_open)`` of the coordinate."""
    from ..config import get_path

    coord, leaf = pm.group("coord"), pm.group("leaf")
    if coord not in PAIR_COORDINATES:
        raise ConfigError(f"a complex pair is tuned by .wn, .zeta, .re or .im, got .{coord}", field)
    try:
        get_path(cfg.raw, pm.group("base"))
    except ConfigError as e:
        raise key_error(cfg, pm.group("base"), e, field) from None
    _pair_entries(cfg.raw, pm.group("base"), int(pm.group("index")), field)
    pole = leaf == "poles"
    if coord in ("wn", "im"):
        return 0.0, math.inf, True
    if coord == "zeta":
        if pole and not (lo > 0 and hi < 1):
            raise ConfigError(f"a pole pair must stay complex and in the open left half-plane, 0 < zeta < 1; got "
                              f"{lo:g}:{hi:g}", field)
        if not pole and not (lo > -1 and hi < 1):
            raise ConfigError(f"a zero pair must stay complex, -1 < zeta < 1; got {lo:g}:{hi:g}", field)
        return -1.0, 1.0, True
    if pole and hi >= 0:  # re
        raise ConfigError(f"a pole pair must stay in the open left half-plane (hi < 0), got hi = {hi:g}", field)
    return (-math.inf, 0.0, True) if pole else (-math.inf, math.inf, True)


def _coordinates(z) -> dict:
    """``[re, im]`` -> its four pair coordinates."""
    re_, im = float(z[0]), float(z[1])
    wn = math.hypot(re_, im)
    return {"re": re_, "im": im, "wn": wn, "zeta": -re_ / wn}


def apply_design(raw: dict, design: dict) -> None:
    """Write ``design`` ``{key: value}`` into the raw config ``raw`` (in place).

    A plain key is set as ``--set`` sets it (:func:`strongarm.config.apply_override`);
    a pair coordinate (``...poles[0].wn``) rewrites the pair's two entries, ``[re, im]``
    and ``[re, -im]``, from the coordinates given and the configured ones of the rest
    (``re = -zeta wn``, ``im = wn sqrt(1 - zeta^2)``).  The pairs are matched on ``raw``
    as it is given, before anything is written.
    """
    from ..config import apply_override

    pairs: dict = {}
    for key, v in design.items():
        pm = _PAIR.match(key)
        if pm is None:
            apply_override(raw, key, float(v))
            continue
        coord = pm.group("coord")
        if coord not in PAIR_COORDINATES:
            raise ConfigError(f"a complex pair is tuned by .wn, .zeta, .re or .im, got .{coord}", key)
        pairs.setdefault((pm.group("base"), int(pm.group("index"))), {})[coord] = float(v)
    found = {}
    for base, index in pairs:  # match every pair before any entry is rewritten
        found[(base, index)] = _pair_entries(raw, base, index, f"{base}[{index}]")
    for (base, index), given in pairs.items():
        kinds = {PAIR_COORDINATES[c] for c in given}
        if len(kinds) > 1:
            raise ConfigError("a complex pair is tuned by .wn/.zeta or by .re/.im, not by both", f"{base}[{index}]")
        entries, i, j = found[(base, index)]
        c = _coordinates(entries[i])
        c.update(given)
        if kinds == {"polar"}:
            wn, zeta = c["wn"], c["zeta"]
            re_, im = -zeta * wn, wn * math.sqrt(max(0.0, 1.0 - zeta * zeta))
        else:
            re_, im = c["re"], c["im"]
        entries[i], entries[j] = [re_, im], [re_, -im]


def configured_value(cfg, key: str) -> float:
    """The configured value of a design variable's key (a pair coordinate from its entry)."""
    from ..config import get_path

    pm = _PAIR.match(key)
    if pm is None:
        return float(get_path(cfg.raw, key))
    entries, i, _j = _pair_entries(cfg.raw, pm.group("base"), int(pm.group("index")), key)
    return _coordinates(entries[i])[pm.group("coord")]


def _with(cfg, key: str, value: float) -> None:
    import copy

    from ..config import validate

    raw = copy.deepcopy(cfg.raw)
    apply_design(raw, {key: value})
    validate(raw, cfg.source)


def encode(variables, design: dict) -> np.ndarray:
    """Design ``{key: value}`` -> unit coordinates."""
    return np.array([v.to_unit(design[v.key]) for v in variables], float)


def decode(variables, u) -> dict:
    """Unit coordinates -> design ``{key: value}``."""
    return {v.key: v.from_unit(x) for v, x in zip(variables, np.atleast_1d(u))}
