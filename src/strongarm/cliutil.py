"""What every ``strongarm`` command shares: a parser whose errors are one line (exit 2), and the
checks of the files a command writes.  The subcommands that live in their own packages
(``design``, ``identify``, ``serve``) import these from here, never from :mod:`strongarm.cli`,
so the imports run one way."""

from __future__ import annotations

import argparse
from pathlib import Path

from .errors import ConfigError

__all__ = ["Parser", "UsageError", "output_path", "figure_path", "outputs", "FIGURE_SUFFIXES"]


class Parser(argparse.ArgumentParser):
    """argparse with one-line errors and exit status 2."""

    def error(self, message):  # noqa: D401
        field, text = None, message
        if message.startswith("argument ") and ": " in message:  # "argument -o/--output: invalid ..."
            name, text = message[len("argument "):].split(": ", 1)
            field = name.split("/")[-1]
        raise UsageError(text, field, self.prog)


class UsageError(Exception):
    """A command line argparse refuses: ``message``, the option it is about (``field``, None when
    it is about the whole line) and the command (``prog``).  The CLI prints it as every error,
    ``strongarm: error: FIELD: MESSAGE``, in one line, with where the help is, and exits 2."""

    def __init__(self, message: str, field: str | None = None, prog: str = "strongarm"):
        self.message, self.field, self.prog = message, field, prog
        super().__init__(f"{field}: {message}" if field else message)


def output_path(path: str, force: bool, what: str = "-o") -> Path:
    """A path to write: refuse to overwrite an existing file unless ``force``."""
    p = Path(path)
    if p.exists() and p.is_dir():
        raise ConfigError(f"{p} is a directory, not a file", what)
    if p.exists() and not force:
        raise ConfigError(f"{p} exists; use --force to overwrite it", what)
    if not p.parent.exists():
        raise ConfigError(f"folder {p.parent} does not exist", what)
    return p


FIGURE_SUFFIXES = (".png", ".pdf", ".svg")


def figure_path(path: str, force: bool, what: str = "--png") -> Path:
    """:func:`output_path` for a figure: the name must say a format matplotlib writes."""
    p = output_path(path, force, what)
    if p.suffix.lower() not in FIGURE_SUFFIXES:
        raise ConfigError("the figure must end in .png, .pdf or .svg", what)
    return p


def outputs(args) -> tuple[Path | None, Path | None]:
    """``-o`` and ``--png`` of a command, checked, and never one file for both."""
    out = output_path(args.output, args.force) if args.output else None
    png = figure_path(args.png, args.force) if args.png else None
    if out is not None and png is not None and out.resolve() == png.resolve():
        raise ConfigError(f"-o and --png both name {out}: one would overwrite the other", "--png")
    return out, png
