"""The designed config: the base config with the design's values, as TOML.

The file is complete (every table of the base config after ``--variant`` and
``--set``) so ``strongarm analyze / delays / simulate / export-c`` take it as it
is; the base's ``[variants]`` are left out (they would be merged over the
designed values, which is not what the design was checked for), and a comment
header says where the values came from; :func:`strongarm.configfile.write` writes it and
reads it back before the file is kept.
"""

from __future__ import annotations

import copy
from pathlib import Path


__all__ = ["designed_raw", "write_config"]


def designed_raw(cfg, design: dict) -> dict:
    """``cfg.raw`` with the design applied and ``variants`` removed."""
    from .variables import apply_design

    raw = copy.deepcopy(cfg.raw)
    raw.pop("variants", None)
    apply_design(raw, design)
    if design and isinstance(raw.get("title"), str):
        raw["title"] = raw["title"] + " [designed: " + ", ".join(f"{k} = {v:.6g}" for k, v in design.items()) + "]"
    return raw


def write_config(path: Path, cfg, design: dict, header: str = "") -> Path:
    """Write the designed config to ``path`` (already checked for overwriting by the CLI)
    with :func:`strongarm.configfile.write` (read back and validated before it is kept)."""
    from ..configfile import write

    return write(designed_raw(cfg, design), path, force=True, header=header)
