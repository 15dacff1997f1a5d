"""Run a config's simulation: the one entry point used by the CLI and the API.

``simulate_config(cfg, ...)`` takes the ``[simulation]`` table of a config
(duration, step, sampling, limits, the default manoeuvre) and lets each
setting be overridden, builds the :class:`~strongarm.sim.model.SimModel`,
runs it and returns the result and its summary.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import ConfigError, InputError, ModelError
from .engine import MAX_STEPS, SimResult, check_sample_time, simulate
from .inputs import Signal, from_mapping, parse_spec
from .model import Limits, SimModel, build_sim_model
from .summary import Reference, summarize

__all__ = ["SimRun", "simulate_config", "write_csv", "settings", "config_model", "config_input", "config_load", "dividing_step"]


@dataclass
class SimRun:
    """A finished run: the model, the trajectories, and the JSON summary."""

    model: SimModel
    result: SimResult
    summary: dict
    input: Signal
    load: Signal | None


def settings(cfg) -> dict:
    """The ``[simulation]`` settings of a loaded config as a plain dict."""
    s = cfg.model.simulation
    return dict(
        duration=s.duration, dt=s.dt, method=s.method, Ts=s.Ts, discretization=s.discretization,
        prewarp_rad_s=s.prewarp_rad_s, computation_delay=s.computation_delay, input=s.input, load=s.load,
        limits=s.limits, initial=s.initial,
    )


def config_model(cfg, Ts: float | None, system=None, replay: bool = False, assembler=None) -> SimModel:
    """The :class:`SimModel` of a config with its ``[simulation]`` sampling and command limits,
    sampled at ``Ts`` (None: continuous); ``system`` if it is already built; ``assembler``: see
    :func:`~strongarm.sim.model.build_sim_model`."""
    from ..config import build_system

    st = settings(cfg)
    L = st["limits"]
    limits = Limits(
        lo=-math.inf if L.command_min is None else L.command_min,
        hi=math.inf if L.command_max is None else L.command_max,
        rate=math.inf if L.rate_max is None else L.rate_max,
    )
    return build_sim_model(
        build_system(cfg) if system is None else system, Ts=Ts, discretization=st["discretization"],
        prewarp_rad_s=st["prewarp_rad_s"], computation_delay=st["computation_delay"], limits=limits, replay=replay,
        assembler=assembler,
    )


def config_input(cfg, spec: str | None = None) -> Signal:
    """The person's input: ``spec`` (``--input``) if given, else the config's ``[simulation.input]``."""
    st = settings(cfg)
    if spec is not None:
        return parse_spec(spec, "--input")
    if st["input"] is not None:
        return from_mapping(st["input"], "simulation.input", Path(cfg.source).parent)
    raise ConfigError(
        "no input: the config has no [simulation.input] and no --input was given "
        "(a zero input is never assumed)", "simulation.input",
    )


def config_load(cfg, spec: str | None = None) -> Signal | None:
    """The external load: ``spec`` (``--load``) if given, else the config's ``[simulation.load]``."""
    st = settings(cfg)
    if spec is not None:
        return parse_spec(spec, "--load")
    if st["load"] is not None:
        return from_mapping(st["load"], "simulation.load", Path(cfg.source).parent)
    return None


def dividing_step(Ts: float, dt: float) -> float:
    """The largest step ``<= dt`` that divides the controller's sample time ``Ts``."""
    n = max(1, int(math.ceil(Ts / dt - 1e-9)))
    return Ts / n


def _blame(e: ModelError, cfg) -> ModelError:
    """An error on the whole ``model`` (too stiff to run, not finite) named after the config's most
    extreme parameter, the likely cause; any other error as it is."""
    from ..config import extreme_hint

    blame = extreme_hint(cfg.model) if e.field == "model" else None
    return e if blame is None else ModelError(f"{e.message}; {blame[1]}", blame[0])


def simulate_config(
    cfg,
    duration: float | None = None,
    dt: float | None = None,
    input_spec: str | None = None,
    load_spec: str | None = None,
    replay: str | Path | None = None,
    replay_column: str = "f_eh",
    replay_time: str = "t",
    Ts: float | None = None,
    method: str | None = None,
    record_every: int = 1,
    stability=None,
    max_steps: int = MAX_STEPS,
) -> SimRun:
    """Simulate a loaded config; arguments override its ``[simulation]`` table.

    ``stability``: :func:`strongarm.analysis.exact.stability` of this config's system, computed
    already (the designer's server has it for the verdicts); the run's reference root
    (:func:`reference`) is then taken from it instead of being computed again.  It must be the
    result for this very config.  It may also be a callable returning it (or None: computed here),
    called once the run is done (the designer's run process starts before the verdicts exist).
    ``max_steps``: see :func:`strongarm.sim.engine.simulate`; a model too stiff for it is refused
    naming the config's most extreme parameter.
    """
    st = settings(cfg)
    duration_given = duration is not None
    dt_given = dt is not None
    duration = st["duration"] if duration is None else _number(duration, "--duration")
    dt = st["dt"] if dt is None else _number(dt, "--dt")
    Ts_given = Ts is not None
    Ts = st["Ts"] if Ts is None else (None if _number(Ts, "--Ts") == 0 else float(Ts))
    if Ts is not None and replay is None:  # before the controller is discretised at it
        try:
            check_sample_time(Ts, duration)
        except InputError as e:
            raise _config_field(e, {"--Ts": Ts_given}) from None
    method = method or st["method"]
    from ..config import build_system

    system = build_system(cfg)
    try:
        model = config_model(cfg, Ts, system=system, replay=replay is not None)
    except ModelError as e:
        raise _blame(e, cfg) from None
    if replay is not None:
        if input_spec is not None:
            raise InputError("give either --input or --replay, not both", "--replay")
        human = from_mapping({"kind": "csv", "file": str(replay), "column": replay_column, "time": replay_time}, "--replay")
        t_rec = human.data[0]
        tol = 1e-9 * max(1.0, abs(t_rec[-1]))
        if abs(t_rec[0]) > tol:
            raise InputError(
                f"the recording starts at {replay_time} = {t_rec[0]:g} s, the replay at 0: shift its time "
                f"column to start at 0 (strongarm.hil.to_replay_csv does this for HIL logs)", "--replay")
        if not duration_given:
            duration = float(t_rec[-1])  # the whole recording, not the config's duration
        elif duration > t_rec[-1] + tol:
            raise InputError(
                f"--duration {duration:g} s is longer than the recording ({t_rec[-1]:g} s): the force "
                "after its end is unknown", "--duration")
    else:
        human = config_input(cfg, input_spec)
    load = config_load(cfg, load_spec)
    try:
        result = simulate(model, human, load, duration=duration, dt=dt, method=method, initial=st["initial"],
                          record_every=record_every, max_steps=int(max_steps))
    except InputError as e:
        raise _config_field(e, {"--duration": duration_given or replay is not None, "--dt": dt_given,
                                "--Ts": Ts_given}) from None
    except ModelError as e:
        raise _blame(e, cfg) from None
    if callable(stability):
        stability = stability()
    ref, why = reference(system, model, st, stability)
    summary = summarize(result, reference=ref, no_reference=why)
    summary["input"] = {"signal": model.human_input, "spec": human.describe()}
    summary["load"] = load.describe() if load is not None else None
    summary["notes"] = summary.get("notes", []) + [n for n in result.notes if n not in summary.get("notes", [])]
    if replay is not None:
        summary["notes"].append(f"replay: the recorded {replay_column} drives the extender; the human model is bypassed")
    return SimRun(model, result, summary, human, load)


def reference(system, model: SimModel, st: dict, known=None) -> tuple[Reference | None, str | None]:
    """The rightmost root of the loop a run simulates, from the analyses, to cross-check the run's
    verdict (:mod:`strongarm.sim.summary`): ``(Reference, None)``, or ``(None, why not)``.

    Exact roots (delay-free) or the spectral method (delays) of
    :func:`strongarm.analysis.exact.stability`; for a digital controller the sampled loop's
    eigenvalues (:func:`strongarm.analysis.sampled.sampled_stability`; with reflex delays the loop
    lifted over one sample, :mod:`strongarm.analysis.sampled_delay`).  Only a
    linear run is the analysed loop: a recorded force (replay), a nonlinear load or command
    limits have no such root.  ``known``: ``stability(system)`` computed already, used for a
    continuous controller instead of computing it again."""
    from ..analysis.exact import has_active_delays, stability
    from ..analysis.sampled import sampled_stability
    from ..errors import StrongarmError

    if model.human_input == "f_eh_recorded":
        return None, "a replay drives the device by a recorded force: the analysed loop (with the person) is not simulated"
    if model.nonlinear is not None:
        return None, f"the {model.nonlinear['kind']} load makes the simulated model nonlinear"
    if model.limits.active:
        return None, "the command limits make the simulated model nonlinear"
    try:
        if model.digital is not None:
            r = sampled_stability(system, model.Ts, st["discretization"], st["prewarp_rad_s"], st["computation_delay"],
                                  margins=False)
            how = "the lifted sampled loop with its delays" if has_active_delays(system) else "sampled-loop eigenvalues"
            return Reference(complex(r.rightmost_root), bool(r.stable),
                             f"{how} at Ts = {model.Ts:g} s (equivalent s = log(z) / Ts)"), None
        r = stability(system) if known is None else known
    except StrongarmError as e:
        return None, f"the analysis failed ({e})"
    if not math.isfinite(r.rightmost_root.real):
        return None, "the loop has no roots"
    return Reference(complex(r.rightmost_root), bool(r.stable), r.method), None


def _number(v, field: str) -> float:
    if isinstance(v, bool):
        raise InputError(f"must be a number, got {v!r}", field)
    try:
        return float(v)
    except (TypeError, ValueError):
        raise InputError(f"must be a number, got {v!r}", field) from None


def _config_field(e: InputError, given: dict) -> InputError:
    """Name ``simulation.dt`` rather than ``--dt`` when the value came from the config."""
    if e.field in given and not given[e.field]:
        return InputError(e.message, "simulation." + e.field[2:])
    return e


def write_csv(run: SimRun, path: Path) -> None:
    """All signals on the time grid, one column each, with a header line."""
    r = run.result
    cols = ["t"] + list(r.inputs) + list(r.signals)
    data = [r.t] + [r.inputs[k] for k in r.inputs] + [r.signals[k] for k in r.signals]
    with Path(path).open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(cols)
        for row in np.column_stack(data):
            w.writerow([f"{v:.10g}" for v in row])
