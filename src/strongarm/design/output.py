"""The designed config: the base config with the design's values, as TOML.

The file is complete (every table of the base config after ``--variant`` and
``--set``) so ``strongarm analyze / delays / simulate / export-c`` take it as it
is; the base's ``[variants]`` are left out (they would be merged over the
designed values, which is not what the design was checked for), and a comment
header says where the values came from.  No TOML writer is among the project's
dependencies, so :func:`dumps` writes the subset of TOML a config uses (tables,
numbers, strings, booleans, arrays, inline tables) and :func:`write_config`
reads the text back and validates it before writing anything.
"""

from __future__ import annotations

import copy
import json
import math
import tomllib
from pathlib import Path

from ..errors import ConfigError

__all__ = ["designed_raw", "dumps", "write_config"]


def designed_raw(cfg, design: dict) -> dict:
    """``cfg.raw`` with the design applied and ``variants`` removed."""
    from .paths import set_value

    raw = copy.deepcopy(cfg.raw)
    raw.pop("variants", None)
    for k, v in design.items():
        set_value(raw, k, float(v))
    if design and isinstance(raw.get("title"), str):
        raw["title"] = raw["title"] + " [designed: " + ", ".join(f"{k} = {v:.6g}" for k, v in design.items()) + "]"
    return raw


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() and k.isascii() else json.dumps(k)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"cannot write the non-finite number {v}", "-o")
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x)}" for k, x in v.items()) + " }"
    raise ConfigError(f"cannot write a value of type {type(v).__name__}", "-o")


def dumps(raw: dict, header: str = "") -> str:
    """TOML text of a config mapping (tables as ``[a.b]`` sections)."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []

    def table(d: dict, prefix: str):
        scalars = [(k, v) for k, v in d.items() if not isinstance(v, dict)]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        if prefix and (scalars or not subs):
            lines.append("")
            lines.append(f"[{prefix}]")
        for k, v in scalars:
            lines.append(f"{_key(k)} = {_value(v)}")
        for k, v in subs:
            table(v, f"{prefix}.{_key(k)}" if prefix else _key(k))

    table(raw, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def write_config(path: Path, cfg, design: dict, header: str = "") -> Path:
    """Write the designed config to ``path`` (already checked for overwriting) after
    reading the text back and validating it."""
    from ..config import validate

    raw = designed_raw(cfg, design)
    text = dumps(raw, header)
    back = tomllib.loads(text)
    validate(back, str(path))
    if back != raw:  # pragma: no cover - the writer lost something
        raise ConfigError("internal: the designed config does not read back as written", "-o")
    Path(path).write_text(text)
    return Path(path)
