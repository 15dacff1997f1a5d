"""Configs and systems for a (design, person) pair, built once and cached.

A design and a person are both ``{config key: value}`` mappings applied over the
base config exactly as ``--set`` applies them
(:meth:`strongarm.config.LoadedConfig.with_value`, which revalidates; a complex pair's
coordinates through :func:`.variables.apply_design`); the
system is :func:`strongarm.config.build_system` of the result.  The search asks
for the same pairs repeatedly (active set, adversary starts, polish), hence the
cache (least recently built dropped first).
"""

from __future__ import annotations

from collections import OrderedDict
from dataclasses import dataclass, field

__all__ = ["Builder"]


def _key(d: dict) -> tuple:
    return tuple(sorted((k, float(v)) for k, v in d.items()))


@dataclass
class Builder:
    """Builds and caches ``LoadedConfig`` and ``CoupledSystem`` for ``(design, person)``.

    Attributes
    ----------
    cfg : LoadedConfig
        The base config (after ``--set`` and ``--variant``).
    max_items : int
        Cache size.
    builds : int
        Systems built so far (for the benchmark and the certificate).
    """

    cfg: object
    max_items: int = 4096
    builds: int = 0
    _cfgs: OrderedDict = field(default_factory=OrderedDict, repr=False)
    _systems: OrderedDict = field(default_factory=OrderedDict, repr=False)
    _memo: OrderedDict = field(default_factory=OrderedDict, repr=False)

    def config(self, design: dict, person: dict):
        """The base config with ``design`` then ``person`` applied (validated)."""
        import copy

        from ..config import LoadedConfig, apply_override, validate
        from .variables import apply_design

        k = (_key(design), _key(person))
        c = self._cfgs.get(k)
        if c is None:
            raw = copy.deepcopy(self.cfg.raw)
            apply_design(raw, design)  # pair coordinates (poles[0].wn) write both entries of the pair
            for path, v in person.items():
                apply_override(raw, path, float(v))
            c = LoadedConfig(raw, validate(raw, self.cfg.source), self.cfg.source, self.cfg.variant, self.cfg.sets)
            self._put(self._cfgs, k, c)
        return c

    def system(self, design: dict, person: dict):
        """:func:`~strongarm.config.build_system` of :meth:`config`."""
        from ..config import build_system

        k = (_key(design), _key(person))
        s = self._systems.get(k)
        if s is None:
            s = build_system(self.config(design, person))
            self.builds += 1
            self._put(self._systems, k, s)
        return s

    def memo(self, tag: str, design: dict, person: dict, fn):
        """``fn()`` once per ``(tag, design, person)`` (a requirement's margin, an objective's value)."""
        k = (tag, _key(design), _key(person))
        if k in self._memo:
            self._memo.move_to_end(k)
            return self._memo[k]
        v = fn()
        self._put(self._memo, k, v)
        return v

    def __getstate__(self):
        # a builder travels (to a worker) as its config only: the caches are derived, hold systems
        # that do not pickle, and may be growing in another thread while a worker serialises it
        return {"cfg": self.cfg, "max_items": self.max_items, "builds": self.builds}

    def __setstate__(self, state):
        self.__dict__.update(state, _cfgs=OrderedDict(), _systems=OrderedDict(), _memo=OrderedDict())

    def _put(self, store: OrderedDict, k, v) -> None:
        store[k] = v
        if len(store) > self.max_items:
            store.popitem(last=False)
