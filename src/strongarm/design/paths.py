"""Config paths for design variables: the dotted keys of ``--set`` plus one list index.

``compensator.H1.poles[1]`` names the second (real) pole of a transfer-function
compensator given by ``zeros``/``poles``/``gain`` (a fixed-order compensator);
every other key is a plain dotted path and goes to
:func:`strongarm.config.get_path` / :func:`strongarm.config.apply_override`
unchanged.
"""

from __future__ import annotations

import re

from ..errors import ConfigError

__all__ = ["split_index", "get_value", "set_value"]

_IDX = re.compile(r"^(.*)\[(\d+)\]$")


def split_index(key: str) -> tuple[str, int | None]:
    """``"a.b[2]"`` -> ``("a.b", 2)``; ``"a.b"`` -> ``("a.b", None)``."""
    m = _IDX.match(key)
    return (m.group(1), int(m.group(2))) if m else (key, None)


def get_value(raw: dict, key: str):
    """The value at ``key`` (raises :class:`ConfigError` naming it when unknown)."""
    from ..config import get_path

    base, i = split_index(key)
    v = get_path(raw, base)
    if i is None:
        return v
    if not isinstance(v, list) or i >= len(v):
        raise ConfigError(f"{base} has no element {i}", key)
    return v[i]


def set_value(raw: dict, key: str, value) -> None:
    """Set ``key`` in ``raw`` (an existing key; a list element must exist)."""
    from ..config import apply_override, get_path

    base, i = split_index(key)
    if i is None:
        apply_override(raw, base, value)
        return
    lst = list(get_path(raw, base))
    if i >= len(lst):
        raise ConfigError(f"{base} has no element {i}", key)
    lst[i] = value
    apply_override(raw, base, lst)
