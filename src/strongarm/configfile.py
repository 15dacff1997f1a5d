"""Writing a config back to TOML: one writer for every command that writes a config
(``design -o``, ``identify --into CONFIG -o``, the designer's "save").

:func:`dumps` writes the subset of TOML a config uses (tables as ``[a.b]``
sections, numbers, strings, booleans, arrays, inline tables); the standard
library reads TOML but does not write it.  :func:`write` reads the text back,
checks it equals what was meant, validates it with the config loader and only
then puts the file in place (through a temporary name, so a failed check leaves
nothing behind and an existing file is replaced only when ``force``).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tomllib
from pathlib import Path

from .errors import ConfigError

__all__ = ["dumps", "write"]


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() and k.isascii() else json.dumps(k)


def _value(v, field: str) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise ConfigError(f"cannot write the non-finite number {v} to TOML", field)
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_value(x, field) for x in v) + "]"
    if isinstance(v, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(x, field)}" for k, x in v.items()) + " }"
    raise ConfigError(f"cannot write a value of type {type(v).__name__} to TOML", field)


def dumps(raw: dict, header: str = "", field: str = "-o") -> str:
    """TOML text of a config mapping, ``header`` as leading comment lines."""
    lines = [f"# {h}" if h else "#" for h in header.splitlines()] if header else []

    def table(d: dict, prefix: str):
        scalars = [(k, v) for k, v in d.items() if not isinstance(v, dict)]
        subs = [(k, v) for k, v in d.items() if isinstance(v, dict)]
        if prefix and (scalars or not subs):
            lines.append("")
            lines.append(f"[{prefix}]")
        for k, v in scalars:
            lines.append(f"{_key(k)} = {_value(v, field)}")
        for k, v in subs:
            table(v, f"{prefix}.{_key(k)}" if prefix else _key(k))

    table(raw, "")
    return "\n".join(lines).lstrip("\n") + "\n"


def write(raw: dict, path, *, force: bool = False, header: str = "", field: str = "-o") -> Path:
    """Write ``raw`` to ``path`` after checking that the text reads back as ``raw`` and loads
    as a config.  An existing file is refused unless ``force``."""
    from .config import validate

    p = Path(path)
    if p.suffix != ".toml":
        raise ConfigError("a config file name must end in .toml", field)
    if p.exists() and p.is_dir():
        raise ConfigError(f"{p} is a directory, not a file", field)
    if p.exists() and not force:
        raise ConfigError(f"{p} exists; use --force to overwrite it", field)
    if not p.parent.exists():
        raise ConfigError(f"folder {p.parent} does not exist", field)
    text = dumps(raw, header, field)
    back = tomllib.loads(text)
    if back != raw:  # pragma: no cover - the writer lost something
        raise ConfigError("internal: the config does not read back as written (please report)", field)
    validate(back, str(p))
    tmp = p.with_name(f".{p.name}.tmp{os.getpid()}")
    try:
        tmp.write_text(text, encoding="utf-8")
        os.replace(tmp, p)
    except OSError as e:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise ConfigError(f"{p} cannot be written ({e.strerror or e})", field) from None
    return p
