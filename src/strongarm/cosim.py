"""Co-simulation: the compiled runtime as the simulator's digital controller.

The simulator (:func:`strongarm.sim.engine.simulate`, ``engine="python"``)
calls its digital controller once per sample instant,
``u, x_next = model.digital.step(x, m)`` with the measured signals ``m``.
:class:`SampledLaw` is a :class:`~strongarm.sim.digital.DiscreteController`
that keeps the simulator's own controller and adds a tap:

* it records, at every sample, the measurements, the simulator's
  discretisation's output ``u_py`` and (with a runtime) the C outputs;
* with a :class:`strongarm.runtime.Controller` it feeds the same sample to
  ``sa_step`` and returns the runtime's **command** to the plant: the C
  controller is then in the loop, the simulator integrates the plant
  exactly as in its own sampled-control run, and the Python controller keeps
  running on the same measurements as a shadow (``u_py``).

The measurement vector is extended with the plant signals the runtime needs
and the law does not use (``f_eh, f_en, y_e, v_e``, zero columns in ``Bd``
and ``Dd``): the supervisor checks position and velocity even when the law
does not read them.  The runtime's law state starts at zero, so the
simulator's controller must start there too (true for a run that starts at
rest or at an equilibrium with zero controller input, as the examples do);
otherwise :class:`~strongarm.errors.NotSupportedError`.

No engine internals are touched: the tap is passed as ``model.digital`` of a
copy of the :class:`~strongarm.sim.model.SimModel` (with the extra signals
added to ``meas`` and as zero-gain inputs of the cut-out continuous
controller, where the engine looks them up); the run checks that the engine
called it exactly once per sample.

:func:`fault_injection_table` injects the faults of the runtime's fault table
(NaN, spike, stuck and dropped force samples, a frozen encoder, a late step, a
lost link) into the runtime's inputs in this loop, for the example designs as
``export-c`` writes them (the second table of ``docs/safety.md``).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np

from . import runtime as rt
from .errors import NotSupportedError
from .export import design_from_config
from .sim.digital import DiscreteController
from .sim.inputs import Signal

__all__ = ["SampledLaw", "SampleLog", "Prepared", "prepare", "reference_run", "record_run", "runtime_run", "replay_law",
           "transparent_overrides", "supervisor_interventions", "RUNTIME_SIGNALS", "python_mirror_ss", "INJECTIONS",
           "FaultRow", "HeldSignal", "fault_injection_run", "fault_injection_table", "fault_table_markdown"]

# simulator signal -> runtime input field
RUNTIME_SIGNALS = {"f_eh": "f_eh", "f_en": "f_en", "y_e": "y", "v_e": "v"}


@dataclass
class SampleLog:
    """Per-sample record of a run (arrays of length = number of samples).

    Attributes
    ----------
    t : numpy.ndarray
        Sample instants (s).
    meas : dict of str -> numpy.ndarray
        The measured signals at each sample (simulator names; the law's and the
        runtime's extra ones).
    u_py : numpy.ndarray
        Output of the simulator's discretisation (before any limit).
    x0 : numpy.ndarray
        The simulator controller's state at the first sample.
    law_inputs : tuple of str
        The law's measured signals (the simulator's ``model.meas``).
    u_law, command, mode, faults, status : numpy.ndarray or None
        The runtime's outputs (``None`` without a runtime).  On a sample whose
        step was skipped (an injected lost link) ``u_law`` is NaN, ``mode`` and
        ``faults`` are the controller's state and ``status`` is 0.
    watchdog : numpy.ndarray or None
        True where the watchdog's command drove the plant (a skipped step).
    """

    t: np.ndarray
    meas: dict
    u_py: np.ndarray
    x0: np.ndarray
    law_inputs: tuple
    u_law: np.ndarray | None = None
    command: np.ndarray | None = None
    mode: np.ndarray | None = None
    faults: np.ndarray | None = None
    status: np.ndarray | None = None
    watchdog: np.ndarray | None = None


class SampledLaw(DiscreteController):
    """The simulator's controller ``base`` with a recording tap (and optionally the C runtime).

    Parameters
    ----------
    base : DiscreteController
        The simulator's discretisation (``model.digital``).
    extra : sequence of str
        Plant signals appended to the measurement vector (zero gain).
    controller : strongarm.runtime.Controller, optional
        Configured, not yet active: activated at the first sample with the
        simulator's command there (``u_initial``), then stepped every sample.
    f_en_sensor, v_measured : bool
        Whether ``f_en`` / ``v`` are passed to the runtime as valid.
    inject : callable, optional
        ``inject(k, sample) -> sample``: may alter the runtime's input dict
        (``f_eh, f_en, y, v, t_ns, counter``) at sample ``k``, or return
        ``None`` to skip the step (the previous command is held and the
        watchdog is ticked instead).
    """

    def __init__(self, base: DiscreteController, extra=(), controller: "rt.Controller | None" = None,
                 f_en_sensor: bool = False, v_measured: bool = True, inject=None):
        names = tuple(base.inputs) + tuple(e for e in extra if e not in base.inputs)
        nb = len(base.inputs)
        pad = len(names) - nb
        Bd = np.hstack([base.Bd, np.zeros((base.Bd.shape[0], pad))])
        Dd = np.hstack([base.Dd, np.zeros((base.Dd.shape[0], pad))])
        super().__init__(base.Ad, Bd, base.Cd, Dd, base.Ts, base.method, base.prewarp_rad_s, names, base.output)
        object.__setattr__(self, "base", base)
        object.__setattr__(self, "controller", controller)
        object.__setattr__(self, "f_en_sensor", bool(f_en_sensor))
        object.__setattr__(self, "v_measured", bool(v_measured))
        object.__setattr__(self, "inject", inject)
        object.__setattr__(self, "_rows", [])
        object.__setattr__(self, "_x0", None)
        object.__setattr__(self, "_held", 0.0)

    def step(self, x, m):
        x = np.asarray(x, float)
        m = np.asarray(m, float)
        if m.ndim != 2 or m.shape[0] != 1:
            raise NotSupportedError("the co-simulation runs one sample at a time (no batch)", "simulation")
        nb = len(self.base.inputs)
        u_py, x1 = self.base.step(x, m[:, :nb])
        rows = self._rows
        k = len(rows)
        if k == 0:
            object.__setattr__(self, "_x0", x.copy())
        vals = {n: float(m[0, j]) for j, n in enumerate(self.inputs)}
        row = [float(u_py[0, 0])] + [vals[n] for n in self.inputs]
        c = self.controller
        if c is None:
            rows.append(row)
            return u_py, x1
        if k == 0:
            if x.size and np.any(x != 0.0):
                raise NotSupportedError(
                    "the simulator starts the controller at a non-zero state; the runtime's law starts at zero "
                    "(start the run at rest)", "simulation.initial")
            cfg = c.config
            c.activate(min(max(float(u_py[0, 0]), cfg.u_min), cfg.u_max))
        sample = {"f_eh": vals.get("f_eh", 0.0), "f_en": vals.get("f_en", 0.0), "y": vals.get("y_e", 0.0),
                  "v": vals.get("v_e", 0.0), "t_ns": c.next_t_ns, "counter": (k + 1) & 0xFFFFFFFF}
        if self.inject is not None:
            sample = self.inject(k, dict(sample))
        if sample is None:  # lost link: no step this sample; the watchdog runs on its own clock
            c.skip()  # the step clock advances
            wd = c.watchdog(c.next_t_ns)
            cmd = self._held if wd is None else wd
            object.__setattr__(self, "_held", cmd)
            st = c.status()
            rows.append(row + [math.nan, cmd, st.mode, st.faults_latched, 0, 0.0 if wd is None else 1.0])
            return np.array([[cmd]]), x1
        out = c.step(sample["f_eh"], sample["y"], f_en=sample["f_en"] if self.f_en_sensor else None,
                     v=sample["v"] if self.v_measured else None, t_ns=sample["t_ns"], counter=sample["counter"])
        object.__setattr__(self, "_held", out.command)
        rows.append(row + [out.u_law, out.command, out.mode, out.faults, out.status, 0.0])
        return np.array([[out.command]]), x1

    def log(self) -> SampleLog:
        """The record so far."""
        R = np.asarray(self._rows, float) if self._rows else np.zeros((0, 1 + len(self.inputs)))
        nm = len(self.inputs)
        t = np.arange(R.shape[0]) * self.Ts
        meas = {n: R[:, 1 + j] for j, n in enumerate(self.inputs)}
        lg = SampleLog(t=t, meas=meas, u_py=R[:, 0], x0=self._x0 if self._x0 is not None else np.zeros((1, 0)),
                       law_inputs=tuple(self.base.inputs))
        if self.controller is not None and R.shape[0]:
            lg.u_law = R[:, 1 + nm]
            lg.command = R[:, 2 + nm]
            lg.mode = R[:, 3 + nm].astype(int)
            lg.faults = R[:, 4 + nm].astype(np.int64)
            lg.status = R[:, 5 + nm].astype(np.int64)
            lg.watchdog = R[:, 6 + nm] != 0.0
        return lg

    @property
    def calls(self) -> int:
        return len(self._rows)


@dataclass
class Prepared:
    """A config's sampled-control run, ready to simulate (what ``simulate_config`` builds)."""

    model: object
    human: object
    load: object
    duration: float
    dt: float
    initial: str
    Ts: float


def prepare(cfg, rate_hz: float = 1000.0, duration: float | None = None, input_spec: str | None = None) -> Prepared:
    """The model and inputs of ``simulate_config(cfg, Ts=1/rate_hz)`` (same settings, same order)."""
    from .sim.run import config_input, config_load, config_model, dividing_step, settings

    st = settings(cfg)
    Ts = 1.0 / float(rate_hz)
    model = config_model(cfg, Ts)
    human, load = config_input(cfg, input_spec), config_load(cfg)
    return Prepared(model, human, load, st["duration"] if duration is None else float(duration),
                    dividing_step(Ts, st["dt"]), st["initial"], Ts)


def _extend_controller(ctrl, names):
    """The continuous controller with zero-gain inputs for the extra measured signals (the engine
    looks the measured signals up among its inputs)."""
    from .sim.assemble import Channel

    have = {c.src for c in ctrl.inputs if c.k == 0}
    extra = [n for n in names if n not in have]
    if not extra:
        return ctrl
    z = lambda M: np.hstack([M, np.zeros((M.shape[0], len(extra)))])
    return dataclasses.replace(ctrl, inputs=list(ctrl.inputs) + [Channel(n) for n in extra], Lr=z(ctrl.Lr),
                               Br=z(ctrl.Br))


def _run(prep: Prepared, law: SampledLaw):
    from .sim.engine import simulate

    model = dataclasses.replace(prep.model, digital=law, meas=tuple(law.inputs),
                                controller=_extend_controller(prep.model.controller, law.inputs))
    res = simulate(model, prep.human, prep.load, duration=prep.duration, dt=prep.dt, method="rk4",
                   initial=prep.initial, engine="python")
    steps = int(round(prep.duration / prep.dt))
    ratio = int(round(prep.Ts / prep.dt))
    expected = steps // ratio + 1
    if law.calls != expected and np.all(np.isfinite(res.signals[prep.model.record[0]])):
        raise NotSupportedError(
            f"the engine called the digital controller {law.calls} times for {expected} samples: the "
            "co-simulation needs one call per sample (engine='python')", "simulation")
    return res


def reference_run(prep: Prepared):
    """The simulator's own sampled-control run (``engine="python"``), untouched."""
    from .sim.engine import simulate

    return simulate(prep.model, prep.human, prep.load, duration=prep.duration, dt=prep.dt, method="rk4",
                    initial=prep.initial, engine="python")


def record_run(prep: Prepared, extra=("f_eh", "f_en", "y_e", "v_e")):
    """The simulator's run with a recording tap (no runtime): ``(SimResult, SampleLog)``."""
    law = SampledLaw(prep.model.digital, extra)
    res = _run(prep, law)
    return res, law.log()


def runtime_run(prep: Prepared, config: "rt.Config", inject=None):
    """The simulator's run with the C runtime as its digital controller: ``(SimResult, SampleLog)``."""
    c = rt.Controller(config)
    law = SampledLaw(prep.model.digital, ("f_eh", "f_en", "y_e", "v_e"), c,
                     f_en_sensor=config.f_en_sensor == rt.SENSOR_PRESENT,
                     v_measured=config.v_source == rt.VSRC_MEASURED, inject=inject)
    res = _run(prep, law)
    return res, law.log(), c


def replay_law(config: "rt.Config", log: SampleLog, u_initial: float | None = None):
    """Feed a recorded measurement sequence to a fresh runtime (open loop): ``list[Output]``."""
    c = rt.Controller(config)
    u0 = float(log.u_py[0]) if u_initial is None else float(u_initial)
    c.activate(min(max(u0, config.u_min), config.u_max))
    fen = config.f_en_sensor == rt.SENSOR_PRESENT
    vm = config.v_source == rt.VSRC_MEASURED
    z = np.zeros_like(log.u_py)
    feh, fe, y, v = (log.meas.get(n, z) for n in ("f_eh", "f_en", "y_e", "v_e"))
    outs = []
    for k in range(len(log.u_py)):
        outs.append(c.step(float(feh[k]), float(y[k]), f_en=float(fe[k]) if fen else None,
                           v=float(v[k]) if vm else None))
    return outs


def python_mirror_ss(config: "rt.Config", log: SampleLog) -> np.ndarray:
    """The runtime's state-space law in Python floats, in its documented operation order
    (``acc = 0.0; acc += C_ij x_j ...; acc += D_ij u_j ...``; every product formed)."""
    ss = config.ss
    n, m = ss.n_states, ss.n_inputs
    A = [[ss.a[i][j] for j in range(n)] for i in range(n)]
    B = [[ss.b[i][j] for j in range(m)] for i in range(n)]
    Cm = [ss.c[0][j] for j in range(n)]
    D = [ss.d[0][j] for j in range(m)]
    z = np.zeros_like(log.u_py)
    cols = [log.meas.get(nm, z) for nm in ("f_eh", "f_en", "y_e", "v_e")]
    if config.f_en_sensor != rt.SENSOR_PRESENT:
        cols[1] = z
    x = [0.0] * n
    out = np.empty(len(log.u_py))
    for k in range(len(out)):
        u = [float(c[k]) for c in cols]
        acc = 0.0
        for j in range(n):
            acc = acc + Cm[j] * x[j]
        for j in range(m):
            acc = acc + D[j] * u[j]
        out[k] = acc
        xn = []
        for i in range(n):
            acc = 0.0
            for j in range(n):
                acc = acc + A[i][j] * x[j]
            for j in range(m):
                acc = acc + B[i][j] * u[j]
            xn.append(acc)
        x = xn
    return out


def transparent_overrides(config: "rt.Config") -> dict:
    """Supervisor settings that cannot act on a nominal run (for the equivalence proofs only).

    Every check stays in the step (nothing can be switched off); its threshold
    is put out of a nominal run's reach: limits and ranges at 1e150, spikes at
    1e200, rates at 1e300, release only after 10 s below 1e-300, engage as soon
    as ``|f_eh| >= 2e-300`` with a one-tick ramp, stuck/frozen after 1e6
    identical samples, saturation after an hour.  NOT for a device.
    """
    big, huge = 1e150, 1e200
    dt = config.dt_s
    o = dict(
        u_min=-big, u_max=big, u_rate_max=1e300, sat_time_s=3600.0, law_state_max=1e300,
        release_force=1e-300, engage_force=2e-300, release_time_s=10.0, engage_time_s=dt, engage_ramp_s=dt,
        f_eh_limit=big, f_en_limit=big, y_min=-big, y_max=big, v_limit=big,
        f_eh_raw_min=-huge, f_eh_raw_max=huge, f_en_raw_min=-huge, f_en_raw_max=huge,
        y_raw_min=-huge, y_raw_max=huge, v_raw_min=-huge, v_raw_max=huge,
        f_eh_spike=huge, f_en_spike=huge, y_spike=huge, v_spike=huge,
        stuck_samples=1000000, stuck_v_min=big, enc_v_min=big,
    )
    if config.enc_frozen_samples != 0:
        o["enc_frozen_samples"] = 1000000
    return o


def supervisor_interventions(log: SampleLog) -> list[str]:
    """Every way the supervisor altered the command in a logged runtime run (empty: none).

    The command must equal the law output bit for bit at every sample, with no
    fault latched and no value or rate clamp; the mode must be ACTIVE or, before
    the person engages, RELEASED with the rest command equal to the law output.
    """
    if log.command is None:
        raise NotSupportedError("the log has no runtime outputs", "log")
    out = []
    diff = np.flatnonzero(log.command != log.u_law)
    if diff.size:
        k = int(diff[0])
        out.append(f"{diff.size} sample(s) with command != law output (first at t = {log.t[k]:.3f} s: "
                   f"command {log.command[k]!r}, law {log.u_law[k]!r}, mode {rt.mode_name(log.mode[k])})")
    f = np.flatnonzero(log.faults != 0)
    if f.size:
        k = int(f[0])
        out.append(f"fault(s) latched from t = {log.t[k]:.3f} s: {'|'.join(rt.fault_names(int(log.faults[k])))}")
    cl = np.flatnonzero(log.status & (rt.ST_CMD_CLAMPED | rt.ST_RATE_LIMITED))
    if cl.size:
        out.append(f"{cl.size} sample(s) with the command clamped (first at t = {log.t[int(cl[0])]:.3f} s)")
    bad = np.flatnonzero((log.mode != rt.MODE_ACTIVE) & (log.mode != rt.MODE_RELEASED))
    if bad.size:
        out.append(f"mode {rt.mode_name(log.mode[int(bad[0])])} at t = {log.t[int(bad[0])]:.3f} s")
    act = np.flatnonzero(log.mode == rt.MODE_ACTIVE)
    if act.size and np.any(log.mode[act[0]:] != rt.MODE_ACTIVE):
        k = int(act[0] + np.flatnonzero(log.mode[act[0]:] != rt.MODE_ACTIVE)[0])
        out.append(f"released at t = {log.t[k]:.3f} s after engaging")
    return out


# ------------------------------------------------------------ fault injection
INJECTIONS = (
    ("nan", "NaN force sample (one sample)", "NONFINITE"),
    ("spike", "force spike (2 x f_eh_spike, one sample)", "SPIKE"),
    ("stuck", "stuck force sensor (value frozen)", "STUCK_FORCE"),
    ("dropped", "dropped samples (counter stops 100 ms)", "STALE_SAMPLE"),
    ("frozen", "frozen encoder (position frozen)", "ENCODER_FROZEN"),
    ("late", "late step (5 ms without a step)", "DEADLINE"),
    ("lost", "lost link (no step for 200 ms)", "WATCHDOG"),
)
REST_FRACTION = 0.02  # "at rest": |v| below this share of the nominal run's peak |v|
REST_BOUND_S = 2.0
AFTER_S = 3.0


def _injector(kind: str, k_inj: int, cfg: "rt.Config"):
    state: dict = {}

    def inject(k, s):
        if k == k_inj - 1:
            state["prev"] = dict(s)
        if k == k_inj:
            state["at"] = dict(s)
        if kind == "nan" and k == k_inj:
            s["f_eh"] = math.nan
        elif kind == "spike" and k == k_inj:
            s["f_eh"] = s["f_eh"] + 2.0 * cfg.f_eh_spike
        elif kind == "stuck" and k >= k_inj:
            s["f_eh"] = state["at"]["f_eh"]
        elif kind == "frozen" and k >= k_inj:
            s["y"] = state["at"]["y"]
        elif kind == "dropped" and k_inj <= k < k_inj + 100:
            held = dict(state["prev"])
            held["t_ns"] = s["t_ns"]
            return held
        elif kind == "late" and k_inj <= k < k_inj + 5:
            return None
        elif kind == "lost" and k_inj <= k < k_inj + 200:
            return None
        return s

    return inject


@dataclass
class FaultRow:
    """One injected fault on one design (see :func:`fault_injection_table`)."""

    design: str
    kind: str
    injected: str
    expected: str
    detected: bool
    first: list
    detect_ms: float
    action: str
    peak_after: float
    max_step: float
    step_bound: float
    at_rest: bool
    rest_time_s: float
    passed: bool


@dataclass(frozen=True)
class HeldSignal(Signal):
    """``base`` until ``t_hold``, then held at its value there (derivatives 0): the person holds still."""

    base: Signal | None = None
    t_hold: float = math.inf

    def __call__(self, t, k: int = 0):
        t = np.asarray(t, float)
        if k == 0:
            return self.base(np.minimum(t, self.t_hold), 0)
        return np.where(t < self.t_hold, self.base(t, k), 0.0)

    def max_derivative(self) -> int:
        return self.base.max_derivative()

    @property
    def settle_time(self) -> float:
        return min(self.base.settle_time, self.t_hold)


def _held(sig: Signal, t_hold: float) -> HeldSignal:
    return HeldSignal(sig.kind, sig.params, sig.data, base=sig, t_hold=t_hold)


@functools.lru_cache(maxsize=8)
def _fault_setup(name: str, rate_hz: float):
    """The exported design of an example, its run, the nominal velocity and the injection sample."""
    from .config import load_example

    cfg = load_example(name)
    rc = design_from_config(cfg, rate_hz).runtime_config()
    prep = prepare(cfg, rate_hz)
    ratio = int(round(prep.Ts / prep.dt))
    v_ref = np.asarray(reference_run(prep).signals["v_e"])[::ratio]
    return rc, prep, v_ref, int(np.argmax(np.abs(v_ref)))


def fault_injection_run(name: str, kind: str, rate_hz: float = 1000.0) -> FaultRow:
    """Inject one fault into the example ``name``'s manoeuvre with its exported supervisor values.

    The fault is injected at the sample of the nominal run's peak velocity (so that motion evidence
    exists for the stuck and frozen checks); once the supervisor signals it (the first latched fault,
    or the watchdog's command), the person holds still (the human input is held).  The row passes if
    the expected fault is among the first latched, nothing was latched before, the command stays
    within its limits and rate, and the device is at rest (``|v| < 2 %`` of the nominal peak) within
    2 s of the detection until the end (3 s after the injection).
    """
    rc, prep, v_ref, k_inj = _fault_setup(name, float(rate_hz))
    ratio = int(round(prep.Ts / prep.dt))
    text, expected = {k: (t, e) for k, t, e in INJECTIONS}[kind]
    # run 1: find the detection sample (a short window first, the whole run if nothing is found)
    k_sig = None
    for window in (0.15, AFTER_S):
        probe = dataclasses.replace(prep, duration=(k_inj + round(window / prep.Ts)) * prep.Ts)
        _, lg1, _ = runtime_run(probe, rc, inject=_injector(kind, k_inj, rc))
        acted = np.flatnonzero((lg1.faults[k_inj:] != 0) | lg1.watchdog[k_inj:])
        if acted.size:
            k_sig = k_inj + int(acted[0])
            break
    # run 2: the person holds still from the signal on (run 1 and run 2 agree up to there)
    full = dataclasses.replace(prep, duration=(k_inj + round(AFTER_S / prep.Ts)) * prep.Ts,
                               human=_held(prep.human, k_sig * prep.Ts) if k_sig is not None else prep.human)
    res, lg, _ = runtime_run(full, rc, inject=_injector(kind, k_inj, rc))
    faults = lg.faults
    hit = np.flatnonzero(faults[k_inj:] > 0)
    detected = hit.size > 0
    k_det = k_inj + int(hit[0]) if detected else len(lg.t) - 1
    det_ms = ((k_sig if k_sig is not None else k_det) - k_inj) * prep.Ts * 1e3
    first = rt.fault_names(int(faults[k_det])) if detected else []
    cmd = lg.command
    steps = np.abs(np.diff(cmd))
    bound = rc.u_rate_max * rc.dt_s
    v = np.asarray(res.signals["v_e"])[::ratio]
    v_rest = REST_FRACTION * float(np.max(np.abs(v_ref)))
    moving = np.flatnonzero(np.abs(v[k_inj:]) >= v_rest)
    k_rest = k_inj + (int(moving[-1]) + 1 if moving.size else 0)
    k_from = k_sig if k_sig is not None else k_det
    rest_time = max(0, k_rest - k_from) * prep.Ts
    at_rest = k_rest < len(v) - 1 and rest_time <= REST_BOUND_S
    safe_desc = {rt.CMD_VELOCITY: "ramp to stop (u = 0), latched",
                 rt.CMD_POSITION: "ramp to hold the latched position, latched",
                 rt.CMD_FORCE: "ramp to safe law (weight + damping), latched"}[rc.cmd_kind]
    action = "watchdog ramps to the safe law, step latches WATCHDOG on return" if kind == "lost" else safe_desc
    within = bool(np.all(cmd >= rc.u_min) and np.all(cmd <= rc.u_max) and np.all(steps <= bound * (1 + 1e-9)))
    clean_before = bool(np.all(faults[:k_inj] == 0))
    latched = bool(np.all(faults[k_det:] & faults[k_det] == faults[k_det])) if detected else False
    passed = detected and expected in first and at_rest and within and clean_before and latched
    return FaultRow(name, kind, text, expected, detected, first, det_ms, action, float(np.max(np.abs(cmd[k_inj:]))),
                    float(steps[k_inj - 1:].max()), bound, at_rest, rest_time, passed)


def fault_injection_table(names=("kazerooni_part2", "kazerooni1990", "gadi2013"), rate_hz: float = 1000.0):
    """Every injection of :data:`INJECTIONS` on every named example: a list of :class:`FaultRow`
    (independent deterministic runs, about 1 s each)."""
    return [fault_injection_run(n, k, float(rate_hz)) for n in names for k, _, _ in INJECTIONS]


def fault_table_markdown(rows) -> str:
    """The rows of :func:`fault_injection_table` as a Markdown table (deterministic text)."""
    out = ["| design | injected fault | expected | detected | faults latched first | detection time (ms) | action |"
           " peak \\|command\\| after | max step [bound] | at rest within 2 s | rest time (s) | pass |",
           "|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        out.append(
            f"| {r.design} | {r.injected} | {r.expected} | {'yes' if r.detected else 'no'} | "
            f"{', '.join(r.first) or '-'} | {r.detect_ms:.0f} | {r.action} | {r.peak_after:.4g} | "
            f"{r.max_step:.3g} [{r.step_bound:.3g}] | {'yes' if r.at_rest else 'no'} | {r.rest_time_s:.2f} | "
            f"{'PASS' if r.passed else 'FAIL'} |")
    n_pass = sum(r.passed for r in rows)
    out.append("")
    out.append(f"{n_pass} of {len(rows)} rows pass.")
    return "\n".join(out) + "\n"
