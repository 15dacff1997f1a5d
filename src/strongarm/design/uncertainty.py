"""The uncertainty set: the people (and loads, environments) a design must suit.

Two forms, which may be combined:

* a box of intervals, ``--human human.K=-50%:+50%`` (relative to the configured
  value) or ``--human human.d1=0.02:0.06`` (absolute), any scalar config key;
* a table of people, a CSV file with one row per person and columns named as
  config keys (every row is checked; nothing is sampled between rows).

A table and a box may be combined when they name different keys: each row of
the table is then combined with the box's vertices, centre and samples.

Every person is a dict ``{key: value}`` applied over the config like ``--set``.
An unknown key (of ``--human`` or a table's column) is refused with the config
loader's suggestion of the nearest allowed key.
"""

from __future__ import annotations

import csv
import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError
from .variables import key_error

__all__ = ["Interval", "UncertaintySet", "parse_human", "load_people"]

_NUM = r"[-+]?(?:\d+\.?\d*|\.\d+)(?:[eE][-+]?\d+)?"
_ABS = re.compile(rf"^\s*([A-Za-z_][\w.]*)\s*=\s*({_NUM})\s*:\s*({_NUM})\s*$")
_PCT = re.compile(rf"^\s*([A-Za-z_][\w.]*)\s*=\s*({_NUM})\s*%\s*:\s*({_NUM})\s*%\s*$")

#: Above this many box parameters the vertices are sampled instead of enumerated.
MAX_VERTEX_DIM = 10


@dataclass(frozen=True)
class Interval:
    """One uncertain parameter ``key`` in ``[lo, hi]`` (its units)."""

    key: str
    lo: float
    hi: float


def _check_domain(cfg, key: str, lo: float, hi: float, field: str) -> None:
    from ..config import domain_text, param_domain

    try:
        dlo, dhi, lo_open = param_domain(cfg, key)
    except ConfigError as e:
        raise key_error(cfg, key, e, field) from None
    if lo < dlo or (lo == dlo and lo_open) or hi > dhi:
        raise ConfigError(f"the range [{lo:g}, {hi:g}] leaves the parameter's domain {domain_text(dlo, dhi, lo_open)}", field)


def parse_human(text: str, cfg, option: str = "--human") -> Interval:
    """``"human.K=-50%:+50%"`` or ``"human.d1=0.02:0.06"`` -> :class:`Interval`.

    A relative range is taken about the configured value (which must not be 0).
    """
    m = _PCT.match(text)
    if m:
        key, a, b = m.group(1), float(m.group(2)), float(m.group(3))
        field = f"{option} {key}"
        try:
            v = cfg.raw_value(key)
        except ConfigError as e:
            raise key_error(cfg, key, e, field) from None
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ConfigError("is not a scalar number", field)
        if v == 0:
            raise ConfigError("a relative range needs a non-zero configured value; give LO:HI", field)
        if not (math.isfinite(a) and math.isfinite(b)) or not a < b or a <= -100:
            raise ConfigError(f"expected -P%:+Q% with -100 < -P < Q, got {a:g}%:{b:g}%", field)
        lo, hi = sorted((float(v) * (1 + a / 100), float(v) * (1 + b / 100)))
    else:
        m = _ABS.match(text)
        if not m:
            raise ConfigError(f"expected KEY=LO:HI or KEY=-P%:+P%, got {text!r}", option)
        key, lo, hi = m.group(1), float(m.group(2)), float(m.group(3))
        field = f"{option} {key}"
        if not (math.isfinite(lo) and math.isfinite(hi)) or not lo <= hi:
            raise ConfigError(f"the range must be finite with lo <= hi, got {lo:g}:{hi:g}", field)
    _check_domain(cfg, key, lo, hi, field)
    return Interval(key, lo, hi)


def load_people(path, cfg, option: str = "--people") -> list[dict]:
    """Read a CSV of people: a header of config keys, one numeric row per person."""
    from ..textfile import read_text

    p = Path(path)
    text = read_text(p, option, "file", ConfigError)
    rows = list(csv.reader(text.splitlines()))
    rows = [r for r in rows if r and any(c.strip() for c in r)]
    if len(rows) < 2:
        raise ConfigError(f"{p} needs a header of config keys and at least one row", option)
    keys = [c.strip() for c in rows[0]]
    if len(set(keys)) != len(keys):
        raise ConfigError(f"{p}: a column is named twice", option)
    people = []
    for i, r in enumerate(rows[1:], start=2):
        if len(r) != len(keys):
            raise ConfigError(f"{p} line {i}: {len(r)} values for {len(keys)} columns", option)
        person = {}
        for k, c in zip(keys, r):
            try:
                x = float(c)
            except ValueError:
                raise ConfigError(f"{p} line {i}: {k} = {c.strip()!r} is not a number", option) from None
            if not math.isfinite(x):
                raise ConfigError(f"{p} line {i}: {k} must be finite", option)
            person[k] = x
        people.append(person)
    for k in keys:
        vals = [q[k] for q in people]
        _check_domain(cfg, k, min(vals), max(vals), f"{option} {k}")
    return people


@dataclass(frozen=True)
class UncertaintySet:
    """A box of intervals and/or a finite table of people.

    Attributes
    ----------
    box : tuple of Interval
    people : tuple of dict
        Rows of a people table (each a ``{key: value}``); empty when none.
    """

    box: tuple = ()
    people: tuple = ()
    notes: tuple = field(default=())

    def __post_init__(self):
        bk = {i.key for i in self.box}
        for p in self.people:
            both = bk & set(p)
            if both:
                raise ConfigError("is both in the people table and in a --human range", f"--human {sorted(both)[0]}")

    @property
    def empty(self) -> bool:
        return not self.box and not self.people

    @property
    def free(self) -> tuple:
        """The box intervals with ``lo < hi`` (the dimensions an adversary searches)."""
        return tuple(i for i in self.box if i.hi > i.lo)

    @property
    def keys(self) -> list[str]:
        ks = [i.key for i in self.box]
        for p in self.people:
            ks += [k for k in p if k not in ks]
        return ks

    def rows(self) -> list[dict]:
        """The table's people (one empty person when there is no table)."""
        return [dict(p) for p in self.people] or [{}]

    def point(self, row: dict, u) -> dict:
        """A person: table row ``row`` with the free box parameters at unit coordinates ``u``."""
        out = {i.key: i.lo for i in self.box}
        for i, x in zip(self.free, np.atleast_1d(u) if len(self.free) else []):
            out[i.key] = float(i.lo + min(1.0, max(0.0, float(x))) * (i.hi - i.lo))
        out.update(row)
        return out

    def center(self, row: dict | None = None) -> dict:
        return self.point(row or {}, np.full(len(self.free), 0.5))

    def vertex_units(self, rng: np.random.Generator | None = None, limit: int = 2 ** MAX_VERTEX_DIM) -> np.ndarray:
        """Unit coordinates of the box's vertices (all of them up to ``MAX_VERTEX_DIM``
        free parameters; beyond that ``limit`` random vertices, which is said in notes)."""
        n = len(self.free)
        if n == 0:
            return np.zeros((1, 0))
        if n <= MAX_VERTEX_DIM:
            return np.array(list(itertools.product((0.0, 1.0), repeat=n)))
        rng = rng or np.random.default_rng(0)
        return rng.integers(0, 2, size=(limit, n)).astype(float)

    def samples(self, n: int, rng: np.random.Generator) -> list[dict]:
        """``n`` people drawn uniformly (box) from each row of the table in turn."""
        rows = self.rows()
        out = []
        for k in range(n):
            out.append(self.point(rows[k % len(rows)], rng.uniform(0.0, 1.0, len(self.free))))
        return out
