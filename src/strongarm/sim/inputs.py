"""Time signals that drive a simulation: profiles, CSV columns, recorded forces.

Every signal gives its value and, where the model needs them, its time
derivatives (the servo-reflex arm's velocity reflex acts on the derivative of
``theta_vd``, Gadi et al. eq. 4).  A profile that has no derivative of the
order needed (an ideal step) is refused with a message instead of being
differentiated numerically.

Spec strings (the CLI's ``--input``, ``--load``)::

    step:amp=10,t0=0.5[,rise=0.05]          smooth:to=0.3,t0=1,t1=3[,start=0]
    ramp:amp=5,t0=0,t1=2                     sine:amp=5,freq_hz=0.5[,phase_deg=0,offset=0,t0=0]
    chirp:amp=5,f0_hz=0.1,f1_hz=5,t0=0,t1=10 pulses:amp=10,t0=0.5,width=2,period=4,count=3[,rise=0.2]
    csv:file=run.csv,column=f_eh[,time=t]    zero

``smooth`` is a minimum-jerk (quintic) move; ``pulses`` are smoothed steps
(half-cosine ramps of duration ``rise``).
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError

__all__ = ["Signal", "parse_spec", "from_mapping", "load_csv", "KINDS"]

KINDS = ("zero", "constant", "step", "ramp", "smooth", "sine", "chirp", "pulses", "csv")

_PARAMS = {
    "zero": {},
    "constant": {"value": None},
    "step": {"amp": None, "t0": 0.0, "rise": 0.0},
    "ramp": {"amp": None, "t0": 0.0, "t1": None},
    "smooth": {"to": None, "t0": 0.0, "t1": None, "start": 0.0},
    "sine": {"amp": None, "freq_hz": None, "phase_deg": 0.0, "offset": 0.0, "t0": 0.0},
    "chirp": {"amp": None, "f0_hz": None, "f1_hz": None, "t0": 0.0, "t1": None},
    "pulses": {"amp": None, "t0": 0.0, "width": None, "period": None, "count": 1, "rise": 0.0},
    "csv": {"file": None, "column": None, "time": "t"},
}


@dataclass(frozen=True)
class Signal:
    """A scalar time signal with analytic derivatives.

    Attributes
    ----------
    kind : str
    params : dict
    data : tuple of numpy arrays, optional
        ``(t, values)`` for ``csv``.
    settle_time : float
        Time after which the signal is constant (``inf`` if never).
    """

    kind: str
    params: dict = field(default_factory=dict)
    data: tuple | None = None

    @property
    def settle_time(self) -> float:
        p = self.params
        k = self.kind
        if k in ("zero", "constant"):
            return 0.0
        if k == "step":
            return p["t0"] + p["rise"]
        if k in ("ramp", "smooth"):
            return p["t1"]
        if k == "pulses":
            return p["t0"] + (p["count"] - 1) * p["period"] + p["width"] + p["rise"]
        if k == "chirp":
            return math.inf
        if k == "sine":
            return math.inf if p["amp"] else 0.0
        if k == "csv":
            t, v = self.data
            changes = np.flatnonzero(np.diff(v) != 0)
            return float(t[changes[-1] + 1]) if changes.size else float(t[0])
        return math.inf

    @property
    def period(self) -> float | None:
        """Period (s) of a periodic signal (a sine), else None."""
        if self.kind == "sine" and self.params["amp"]:
            return 1.0 / self.params["freq_hz"]
        return None

    def max_derivative(self) -> int:
        """Highest derivative order that is defined everywhere."""
        k = self.kind
        if k in ("zero", "constant", "sine", "chirp"):
            return 3
        if k == "smooth":
            return 2
        if k in ("step", "pulses"):
            return 1 if self.params["rise"] > 0 else 0
        return 0  # ramp, csv: piecewise linear

    def __call__(self, t, k: int = 0) -> np.ndarray:
        """Value (``k = 0``) or ``k``-th derivative at times ``t``."""
        t = np.asarray(t, float)
        p = self.params
        kind = self.kind
        if k > self.max_derivative() and kind not in ("ramp", "csv"):
            raise InputError(f"the {kind} input has no derivative of order {k}", "input")
        if kind == "zero":
            return np.zeros_like(t)
        if kind == "constant":
            return np.full_like(t, p["value"]) if k == 0 else np.zeros_like(t)
        if kind == "step":
            return p["amp"] * _smooth_step(t, p["t0"], p["rise"], k)
        if kind == "pulses":
            # pulses never overlap (width + rise <= period): at each t only the pulse it falls in and
            # the one before (against rounding of the index) can differ from 0, so those two are
            # summed, not all `count` of them (a count of 1e8 took minutes)
            n, T, out = int(p["count"]), p["period"], np.zeros_like(t)
            here = np.floor((t - p["t0"]) / T) if n > 1 else np.zeros_like(t)
            for j in (here - 1, here):
                a = p["t0"] + np.clip(j, 0, n - 1) * T
                one = _smooth_step(t, a, p["rise"], k) - _smooth_step(t, a + p["width"], p["rise"], k)
                out = out + np.where((j >= 0) & (j < n), one, 0.0)
            return p["amp"] * out
        if kind == "ramp":
            t0, t1 = p["t0"], p["t1"]
            x = np.clip((t - t0) / (t1 - t0), 0.0, 1.0)
            if k == 0:
                return p["amp"] * x
            if k == 1:
                return np.where((t >= t0) & (t < t1), p["amp"] / (t1 - t0), 0.0)
            raise InputError("a ramp has no second derivative; use smooth", "input")
        if kind == "smooth":
            t0, t1 = p["t0"], p["t1"]
            T = t1 - t0
            x = np.clip((t - t0) / T, 0.0, 1.0)
            inside = (t > t0) & (t < t1)
            amp = p["to"] - p["start"]
            if k == 0:
                return p["start"] + amp * (10 * x**3 - 15 * x**4 + 6 * x**5)
            if k == 1:
                return np.where(inside, amp * (30 * x**2 - 60 * x**3 + 30 * x**4) / T, 0.0)
            return np.where(inside, amp * (60 * x - 180 * x**2 + 120 * x**3) / T**2, 0.0)
        if kind == "sine":
            w = 2 * math.pi * p["freq_hz"]
            ph = math.radians(p["phase_deg"])
            on = t >= p["t0"]
            arg = w * (t - p["t0"]) + ph
            vals = [np.sin(arg), w * np.cos(arg), -w * w * np.sin(arg), -(w**3) * np.cos(arg)]
            base = p["offset"] if k == 0 else 0.0
            return np.where(on, base + p["amp"] * vals[k], base + (p["amp"] * math.sin(ph) if k == 0 else 0.0))
        if kind == "chirp":
            t0, t1 = p["t0"], p["t1"]
            f0, f1 = p["f0_hz"], p["f1_hz"]
            c = (f1 - f0) / (t1 - t0)
            tau = np.clip(t - t0, 0.0, t1 - t0)
            phase = 2 * math.pi * (f0 * tau + 0.5 * c * tau**2)
            if k == 0:
                return np.where(t >= t0, p["amp"] * np.sin(phase), 0.0)
            if k == 1:
                return np.where((t >= t0) & (t <= t1), p["amp"] * np.cos(phase) * 2 * math.pi * (f0 + c * tau), 0.0)
            raise InputError("chirp derivatives above the first are not provided", "input")
        if kind == "csv":
            tt, vv = self.data
            if k == 0:
                return np.interp(t, tt, vv)
            if k == 1:
                slope = np.diff(vv) / np.diff(tt)
                i = np.clip(np.searchsorted(tt, t, side="right") - 1, 0, len(slope) - 1)
                return np.where((t >= tt[0]) & (t < tt[-1]), slope[i], 0.0)
            raise InputError("a CSV signal has no second derivative", "input")
        raise InputError(f"unknown input kind {kind!r}", "input")

    def describe(self) -> str:
        if self.kind == "csv":
            return f"csv:{self.params['file']}[{self.params['column']}]"
        return self.kind + ":" + ",".join(f"{k}={v:g}" if isinstance(v, float) else f"{k}={v}" for k, v in self.params.items())


def _smooth_step(t, t0, rise, k):
    """0 -> 1 at ``t0``: ideal (``rise = 0``) or a half-cosine ramp of duration ``rise``."""
    if rise <= 0:
        if k:
            raise InputError("an ideal step has no derivative; give it a rise time (rise=...)", "input")
        return (t >= t0).astype(float)
    x = np.clip((t - t0) / rise, 0.0, 1.0)
    inside = (t > t0) & (t < t0 + rise)
    if k == 0:
        return 0.5 - 0.5 * np.cos(math.pi * x)
    if k == 1:
        return np.where(inside, 0.5 * math.pi / rise * np.sin(math.pi * x), 0.0)
    raise InputError("a smoothed step has no continuous second derivative", "input")


def _num(name, text, field_):
    try:
        v = float(text)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be a number, got {text!r}", field_) from None
    if not math.isfinite(v):
        raise InputError(f"{name} must be finite, got {text!r}", field_)
    return v


def from_mapping(d: dict, field_: str = "input", base: Path | None = None, read_file: bool = True) -> Signal:
    """A :class:`Signal` from a mapping ``{"kind": ..., params...}`` (config tables).

    With ``read_file=False`` a ``csv`` signal is checked but its file is not read
    (the config loader checks the table's structure this way).
    """
    if not isinstance(d, dict):
        raise InputError("must be a table or a spec string", field_)
    kind = d.get("kind")
    if kind not in _PARAMS:
        raise InputError(f"unknown input kind {kind!r}; expected one of {list(KINDS)}", f"{field_}.kind")
    spec = _PARAMS[kind]
    unknown = set(d) - set(spec) - {"kind"}
    if unknown:
        raise InputError(f"unknown key(s) {sorted(unknown)} for kind {kind!r}", field_)
    params = {}
    for key, default in spec.items():
        if key not in d:
            if default is None:
                raise InputError(f"missing key {key!r} for kind {kind!r}", f"{field_}.{key}")
            params[key] = default
            continue
        v = d[key]
        if key in ("file", "column", "time"):
            params[key] = str(v)
        elif key == "count":
            if isinstance(v, bool) or not isinstance(v, (int, float)) or int(v) != v or v < 1:
                raise InputError("count must be a positive integer", f"{field_}.count")
            params[key] = int(v)
        else:
            if isinstance(v, bool):
                raise InputError(f"{key} must be a number", f"{field_}.{key}")
            params[key] = _num(key, v, f"{field_}.{key}")
    _check(kind, params, field_)
    data = None
    if kind == "csv" and read_file:
        path = Path(params["file"])
        if base is not None and not path.is_absolute() and not path.exists():
            path = base / path
        data = load_csv(path, params["column"], params["time"], field_)
    return Signal(kind, params, data)


def _check(kind, p, field_):
    def pos(key):
        if p[key] <= 0:
            raise InputError(f"{key} must be > 0", f"{field_}.{key}")

    for key in ("t0", "rise"):
        if key in p and p[key] < 0:
            raise InputError(f"{key} must be >= 0", f"{field_}.{key}")
    if kind in ("ramp", "smooth", "chirp") and p["t1"] <= p["t0"]:
        raise InputError("t1 must be after t0", f"{field_}.t1")
    if kind == "sine":
        pos("freq_hz")
    if kind == "chirp":
        pos("f0_hz")
        pos("f1_hz")
    if kind == "pulses":
        pos("width")
        pos("period")
        if p["width"] + p["rise"] > p["period"] and p["count"] > 1:
            raise InputError("width + rise must not exceed the period", f"{field_}.width")


def parse_spec(text: str, field_: str = "--input") -> Signal:
    """Parse ``KIND:key=value,...`` (see the module docstring)."""
    kind, _, rest = text.strip().partition(":")
    kind = kind.strip()
    d: dict = {"kind": kind}
    if rest.strip():
        for part in rest.split(","):
            if "=" not in part:
                raise InputError(f"expected key=value in {part!r}", field_)
            k, _, v = part.partition("=")
            k = k.strip()
            v = v.strip()
            if k in d:
                raise InputError(f"{k!r} is given more than once", field_)
            if k in ("file", "column", "time"):
                d[k] = v
            elif k == "count":
                try:
                    d[k] = int(v)
                except ValueError:
                    raise InputError(f"count must be an integer, got {v!r}", field_) from None
            else:
                d[k] = v
    return from_mapping(d, field_)


def load_csv(path: Path, column: str, time: str = "t", field: str = "csv") -> tuple[np.ndarray, np.ndarray]:
    """Read ``time`` and ``column`` from a CSV with a header line.

    Rejects: a missing file or column, an empty table, a non-numeric or missing
    value (naming the line), non-finite values, and non-increasing time; each error names
    ``field`` (the option or config key that gave the file, e.g. ``--replay``).
    """
    from ..textfile import read_text

    path = Path(path)
    text = read_text(path, field, "CSV file", InputError)
    try:
        # (line number, fields) of every non-comment line
        rows = [(n, r) for n, r in ((i, next(csv.reader([ln]), [])) for i, ln in enumerate(text.splitlines(), start=1)
                                    if not ln.lstrip().startswith("#"))]
    except csv.Error as e:
        raise InputError(f"{path}: malformed CSV ({e})", field) from None
    rows = [(n, r) for n, r in rows if any(c.strip() for c in r)]
    if not rows:
        raise InputError(f"{path} is empty", field)
    header = [h.strip() for h in rows[0][1]]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise InputError(f"{path}: repeated column name(s) {dup}", field)
    for name in (time, column):
        if name not in header:
            raise InputError(f"{path}: no column {name!r} (columns: {', '.join(header)})", field)
    it, ic = header.index(time), header.index(column)
    ts, vs, lines = [], [], []
    for lineno, row in rows[1:]:
        if len(row) > len(header):
            raise InputError(f"{path}:{lineno}: {len(row)} fields, the header has {len(header)}", field)
        if len(row) <= max(it, ic) or not row[it].strip() or not row[ic].strip():
            raise InputError(f"{path}:{lineno}: missing value", field)
        try:
            tv, vv = float(row[it]), float(row[ic])
        except ValueError:
            raise InputError(f"{path}:{lineno}: non-numeric value", field) from None
        if not (math.isfinite(tv) and math.isfinite(vv)):
            raise InputError(f"{path}:{lineno}: non-finite value", field)
        ts.append(tv)
        vs.append(vv)
        lines.append(lineno)
    if len(ts) < 2:
        raise InputError(f"{path}: needs at least two rows of data", field)
    t = np.asarray(ts)
    bad = np.flatnonzero(np.diff(t) <= 0)
    if bad.size:
        raise InputError(f"{path}:{lines[bad[0] + 1]}: time does not increase", field)
    return t, np.asarray(vs)
