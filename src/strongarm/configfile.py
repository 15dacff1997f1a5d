"""Writing a config back to TOML (the designer's "save", and every command that writes a config).

The text is the config's raw mapping (after its variant and overrides) written
by ``tomli_w``; it is read back with :func:`strongarm.config.load_config` before
it is kept, so a file strongarm writes is always one strongarm loads.
"""

from __future__ import annotations

import os
from pathlib import Path

import tomli_w

from .errors import ConfigError

__all__ = ["dumps", "write"]


def dumps(raw: dict, header: str = "") -> str:
    """TOML text of a raw config mapping, with ``header`` as leading comment lines."""
    lines = "".join(f"# {h}\n" for h in header.splitlines()) if header else ""
    return lines + tomli_w.dumps(raw)


def write(raw: dict, path, *, force: bool = False, header: str = "", field: str = "-o") -> Path:
    """Write ``raw`` to ``path`` as TOML and check that it loads as the same config.

    An existing file is refused unless ``force`` (nothing a user gave is
    overwritten without saying so); the file is written to a temporary name
    first and renamed, so a failed check leaves no partial file behind.
    """
    from .config import load_config

    p = Path(path)
    if p.suffix != ".toml":
        raise ConfigError("a config file name must end in .toml", field)
    if p.exists() and p.is_dir():
        raise ConfigError(f"{p} is a directory, not a file", field)
    if p.exists() and not force:
        raise ConfigError(f"{p} exists; use --force to overwrite it", field)
    if not p.parent.exists():
        raise ConfigError(f"folder {p.parent} does not exist", field)
    tmp = p.with_name(f".{p.name}.tmp{os.getpid()}")
    tmp.write_text(dumps(raw, header), encoding="utf-8")
    try:
        if load_config(tmp).raw != raw:
            raise ConfigError("the written config does not read back as written (please report)", field)
    except Exception:
        tmp.unlink(missing_ok=True)
        raise
    os.replace(tmp, p)
    return p
