"""Recordings in: frequency responses and time series, read and checked.

Two kinds of CSV file (a header line, ``#`` comment lines allowed):

* a **frequency response**: ``w_rad_s`` or ``f_hz``, then ``re``, ``im`` or
  ``mag``, ``phase_deg`` (magnitude in the model's units, not dB), optionally
  ``coherence`` (0..1) or ``std`` (standard deviation of the complex error of
  each bin, ``E|H_meas - H|^2 = std^2``, in the model's units);
* a **time series**: ``t`` (s, uniformly sampled) and named signal columns,
  e.g. a perturbation ``r``, a position ``y_e``, a force ``f_eh``.

Other column names are mapped with ``columns`` (the CLI's ``--columns
re=real,im=imag``).  Everything a user can get wrong (missing or repeated
columns, NaN, too few rows, non-increasing or non-uniform time, coherence
outside [0, 1], a negative std, non-increasing frequency) raises
:class:`~strongarm.errors.InputError` naming the file, the line or column and
the problem.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = [
    "FrequencyData",
    "TimeData",
    "read_table",
    "load_data",
    "frequency_from_table",
    "time_from_table",
    "CANONICAL",
    "parse_columns",
]

#: the canonical column names a ``--columns`` mapping may rename
CANONICAL = ("w_rad_s", "f_hz", "re", "im", "mag", "phase_deg", "coherence", "std", "t")

MIN_BINS = 3
MIN_SAMPLES = 64


@dataclass(frozen=True)
class FrequencyData:
    """A measured frequency response ``H(j w)``.

    Attributes
    ----------
    w : numpy.ndarray
        Angular frequencies, rad/s, strictly increasing, > 0.
    H : numpy.ndarray
        Complex response at ``w`` (model units).
    coherence : numpy.ndarray or None
        Coherence of each bin (0..1), when known.
    std : numpy.ndarray or None
        Standard deviation of the complex error of each bin (``E|e|^2 = std^2``).
        When given, the fit weights are absolute and the intervals do not
        rescale by the residual.
    source : str
        File name or a description.
    n_avg : int or None
        Segments averaged per bin (from a Welch estimate), for the coherence-based std.
    segments : object or None
        Per-segment spectra (:class:`~strongarm.identify.spectra.SegmentSpectra`)
        when the response was estimated from a time series (for the bootstrap).
    notes : tuple of str
    """

    w: np.ndarray
    H: np.ndarray
    coherence: np.ndarray | None = None
    std: np.ndarray | None = None
    source: str = ""
    n_avg: int | None = None
    segments: object | None = None
    notes: tuple = ()

    @property
    def n_bins(self) -> int:
        return int(self.w.size)

    def subset(self, mask: np.ndarray) -> "FrequencyData":
        """The bins where ``mask`` is true (same source and notes; per-segment data kept)."""
        m = np.asarray(mask, bool)
        return FrequencyData(
            w=self.w[m], H=self.H[m],
            coherence=None if self.coherence is None else self.coherence[m],
            std=None if self.std is None else self.std[m],
            source=self.source, n_avg=self.n_avg,
            segments=None if self.segments is None else self.segments.subset(m),
            notes=self.notes,
        )


@dataclass(frozen=True)
class TimeData:
    """A uniformly sampled recording.

    Attributes
    ----------
    t : numpy.ndarray
        Time, s (uniform, increasing).
    signals : dict of str -> numpy.ndarray
        The other columns, by name.
    source : str
    """

    t: np.ndarray
    signals: dict = field(default_factory=dict)
    source: str = ""

    @property
    def dt(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def n_samples(self) -> int:
        return int(self.t.size)

    def column(self, name: str, what: str) -> np.ndarray:
        if name not in self.signals:
            raise InputError(
                f"{self.source}: no column {name!r} for the {what} (columns: {', '.join(['t'] + list(self.signals))})",
                "DATA")
        return self.signals[name]


def parse_columns(items) -> dict:
    """``["re=real", "im=imag"]`` or ``"re=real,im=imag"`` -> ``{"re": "real", "im": "imag"}``.

    Keys are canonical names (:data:`CANONICAL`) or the signal roles of a time
    series (``input``, ``output``); values are the names in the file.
    """
    if items is None:
        return {}
    if isinstance(items, str):
        items = [items]
    out: dict = {}
    for item in items:
        for part in str(item).split(","):
            part = part.strip()
            if not part:
                continue
            if "=" not in part:
                raise InputError(f"expected NAME=COLUMN, got {part!r}", "--columns")
            k, _, v = part.partition("=")
            k, v = k.strip(), v.strip()
            if not k or not v:
                raise InputError(f"expected NAME=COLUMN, got {part!r}", "--columns")
            if k not in CANONICAL and k not in ("input", "output"):
                raise InputError(f"unknown name {k!r}; known: {', '.join(CANONICAL + ('input', 'output'))}",
                                 "--columns")
            if k in out:
                raise InputError(f"{k!r} is given more than once", "--columns")
            out[k] = v
    return out


def read_table(path) -> tuple[list[str], np.ndarray, list[int]]:
    """A numeric CSV table: ``(header, values (rows x columns), line numbers)``."""
    from ..textfile import read_text

    path = Path(path)
    text = read_text(path, "DATA", "data file", InputError)
    lines = [(i, ln) for i, ln in enumerate(text.splitlines(), start=1) if ln.strip() and not ln.lstrip().startswith("#")]
    if not lines:
        raise InputError(f"{path} is empty", "DATA")
    try:
        rows = list(csv.reader([ln for _, ln in lines]))
    except csv.Error as e:
        raise InputError(f"{path}: malformed CSV ({e})", "DATA") from None
    header = [h.strip() for h in rows[0]]
    if any(not h for h in header):
        raise InputError(f"{path}:{lines[0][0]}: an empty column name in the header", "DATA")
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(f"{path}: repeated column name(s) {dup}", "DATA")
    body = rows[1:]
    nums = [n for n, _ in lines[1:]]
    if not body:
        raise InputError(f"{path}: a header but no data rows", "DATA")
    for lineno, row in zip(nums, body):
        if len(row) != len(header):
            raise InputError(f"{path}:{lineno}: {len(row)} fields, the header has {len(header)}", "DATA")
    try:
        values = np.array(body, dtype=float)
    except ValueError:
        for lineno, row in zip(nums, body):
            for name, c in zip(header, row):
                try:
                    float(c)
                except ValueError:
                    what = "missing value" if not c.strip() else f"non-numeric value {c.strip()!r}"
                    raise InputError(f"{path}:{lineno}: {what} in column {name!r}", "DATA") from None
        raise InputError(f"{path}: non-numeric values", "DATA") from None
    bad = ~np.isfinite(values)
    if bad.any():
        r, c = np.argwhere(bad)[0]
        raise InputError(f"{path}:{nums[r]}: non-finite value ({values[r, c]}) in column {header[c]!r}", "DATA")
    return header, values, nums


def _col(header, values, name):
    return values[:, header.index(name)]


def frequency_from_table(header, values, lines, source: str = "", columns: dict | None = None) -> FrequencyData:
    """A :class:`FrequencyData` from a parsed table (see the module docstring for the columns)."""
    cmap = {k: v for k, v in (columns or {}).items() if k in CANONICAL}
    name = {k: cmap.get(k, k) for k in CANONICAL}
    have = set(header)
    if name["w_rad_s"] in have and name["f_hz"] in have:
        raise InputError(f"{source}: give either {name['w_rad_s']!r} or {name['f_hz']!r}, not both", "DATA")
    if name["w_rad_s"] in have:
        w = _col(header, values, name["w_rad_s"])
        wname = name["w_rad_s"]
    elif name["f_hz"] in have:
        w = 2 * math.pi * _col(header, values, name["f_hz"])
        wname = name["f_hz"]
    else:
        raise InputError(f"{source}: no frequency column ({name['w_rad_s']!r} or {name['f_hz']!r}; "
                         f"columns: {', '.join(header)})", "DATA")
    cart = name["re"] in have or name["im"] in have
    polar = name["mag"] in have or name["phase_deg"] in have
    if cart and polar:
        raise InputError(f"{source}: give either re, im or mag, phase_deg, not both", "DATA")
    if cart:
        for k in ("re", "im"):
            if name[k] not in have:
                raise InputError(f"{source}: column {name[k]!r} is missing (re and im go together)", "DATA")
        H = _col(header, values, name["re"]) + 1j * _col(header, values, name["im"])
    elif polar:
        for k in ("mag", "phase_deg"):
            if name[k] not in have:
                raise InputError(f"{source}: column {name[k]!r} is missing (mag and phase_deg go together)", "DATA")
        mag = _col(header, values, name["mag"])
        if (mag < 0).any():
            i = int(np.flatnonzero(mag < 0)[0])
            raise InputError(f"{source}:{lines[i]}: negative magnitude {mag[i]:g} (mag is |H| in the model's "
                             "units, not dB)", "DATA")
        H = mag * np.exp(1j * np.deg2rad(_col(header, values, name["phase_deg"])))
    else:
        raise InputError(f"{source}: no response columns (re, im or mag, phase_deg; columns: {', '.join(header)})",
                         "DATA")
    if (w <= 0).any():
        i = int(np.flatnonzero(w <= 0)[0])
        raise InputError(f"{source}:{lines[i]}: frequency must be > 0, got {w[i]:g} in column {wname!r}", "DATA")
    d = np.diff(w)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise InputError(f"{source}:{lines[i]}: frequency does not increase", "DATA")
    coh = std = None
    if name["coherence"] in have:
        coh = _col(header, values, name["coherence"])
        if ((coh < 0) | (coh > 1)).any():
            i = int(np.flatnonzero((coh < 0) | (coh > 1))[0])
            raise InputError(f"{source}:{lines[i]}: coherence must be in [0, 1], got {coh[i]:g}", "DATA")
    if name["std"] in have:
        std = _col(header, values, name["std"])
        if (std <= 0).any():
            i = int(np.flatnonzero(std <= 0)[0])
            raise InputError(f"{source}:{lines[i]}: std must be > 0, got {std[i]:g}", "DATA")
    if w.size < MIN_BINS:
        raise InputError(f"{source}: too short: {w.size} frequency bins (at least {MIN_BINS})", "DATA")
    return FrequencyData(w=w, H=H, coherence=coh, std=std, source=source)


def time_from_table(header, values, lines, source: str = "", columns: dict | None = None) -> TimeData:
    """A :class:`TimeData` from a parsed table: ``t`` plus the other columns."""
    tname = (columns or {}).get("t", "t")
    if tname not in header:
        raise InputError(f"{source}: no time column {tname!r} (columns: {', '.join(header)})", "DATA")
    t = _col(header, values, tname)
    if t.size < MIN_SAMPLES:
        raise InputError(f"{source}: too short: {t.size} samples (at least {MIN_SAMPLES})", "DATA")
    d = np.diff(t)
    if (d <= 0).any():
        i = int(np.flatnonzero(d <= 0)[0]) + 1
        raise InputError(f"{source}:{lines[i]}: time does not increase", "DATA")
    dt = (t[-1] - t[0]) / (t.size - 1)
    jitter = np.abs(d - dt).max() / dt
    if jitter > 1e-3:
        i = int(np.argmax(np.abs(d - dt))) + 1
        raise InputError(f"{source}:{lines[i]}: non-uniform sampling (a step of {d[i - 1]:g} s against a mean "
                         f"of {dt:g} s); resample the recording to a uniform grid", "DATA")
    signals = {h: values[:, k].copy() for k, h in enumerate(header) if h != tname}
    if not signals:
        raise InputError(f"{source}: only a time column", "DATA")
    return TimeData(t=t, signals=signals, source=source)


def load_data(path, columns: dict | None = None) -> FrequencyData | TimeData:
    """Read a data file: a frequency response if it has a frequency column, else a time series."""
    header, values, lines = read_table(path)
    cmap = columns or {}
    src = str(path)
    freq_names = {cmap.get("w_rad_s", "w_rad_s"), cmap.get("f_hz", "f_hz")}
    if freq_names & set(header):
        return frequency_from_table(header, values, lines, src, cmap)
    if cmap.get("t", "t") in header:
        return time_from_table(header, values, lines, src, cmap)
    raise InputError(f"{src}: neither a frequency response (w_rad_s or f_hz) nor a time series (t); "
                     f"columns: {', '.join(header)}", "DATA")
