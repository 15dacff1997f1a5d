"""From a coupled system to a simulation model.

The simulation uses the same blocks as the analyses, as signal equations:

extender family (Part I, Part II)::

    y_e  = G_e u_e + S_eh f_eh + S_en f_en      (the extender with its primary loop closed)
    v_e  = s y_e
    f_eh = u_h - S_h y_e                       (or the arm's internal equations, or a recorded force)
    f_en = f_ext + f_nl - E_n y_e              (E_n: the linear part; f_nl: one-sided contact, gravity)
    u_e  = H1 f_eh + H2 f_en                   (controller)

force augmenting device (Gadi et al. eqs 1-8)::

    v_e  = F / (M s + K_f),   y_e = v_e / s,   F = F_A + f_eh + f_en
    f_eh = F_e of the servo-reflex arm (eqs 3-7, delays d1, d2)
    f_en = f_ext + f_nl                        (f_ext includes the weight -W)
    F_A  = (K_A - 1) f_eh - K_d v_e - K_p y_e  (controller)

A continuous controller without limits is part of the linear model; with a
sample time ``Ts`` (digital control, zero-order hold, optional one-sample
computation delay) or with command limits, it is cut out and run separately.
A measured signal that responds instantly to the command (``S_h = I s^2 + ...``
on an extender whose ``G_e`` has relative degree 2) is allowed: sampled, each
sample measures before its command is applied; continuous with limits, the
engine solves the algebraic loop through the limiter (refused only where it
has no unique solution).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ModelError, NotSupportedError
from ..lti import TF, TFMatrix, as_tf
from ..system import CoupledSystem
from .assemble import LinearModel, assemble
from .digital import DiscreteController, discretize

__all__ = ["SimModel", "Limits", "build_sim_model", "HUMAN_PREFIX"]

HUMAN_PREFIX = "human."
S = TF([1.0, 0.0])


@dataclass(frozen=True)
class Limits:
    """Command limits: value (``lo``, ``hi``) and rate (units/s)."""

    lo: float = -math.inf
    hi: float = math.inf
    rate: float = math.inf

    @property
    def active(self) -> bool:
        return math.isfinite(self.lo) or math.isfinite(self.hi) or math.isfinite(self.rate)


@dataclass
class SimModel:
    """Everything the engine needs.

    Attributes
    ----------
    plant : LinearModel
        Continuous part (with the controller inside when ``controller`` is None).
    controller : LinearModel or None
        The cut-out continuous controller (inputs ``meas``, output ``command``).
    digital : DiscreteController or None
        Its discretisation when ``Ts`` is set.
    family : str
        ``"extender"`` or ``"fad"``.
    human_input : str
        ``"u_h"``, ``"theta_vd"``, or ``"f_eh"`` (replay of a recorded force).
    command : str
        ``"u_e"`` or ``"F_A"``.
    meas : tuple of str
        Controller inputs.
    nonlinear : dict or None
        ``{"kind": "contact" | "gravity", ...}`` producing ``f_nl`` from ``y_e, v_e``.
    limits : Limits
    delays : dict
        Delay values (s).
    load : float
        Constant external force (the weight ``-W``), added to ``f_ext``.
    Ts : float or None
    computation_delay : bool
    record : list of str
        Signals written to the output.
    notes : list of str
    """

    plant: LinearModel
    controller: LinearModel | None
    digital: DiscreteController | None
    family: str
    human_input: str
    command: str
    meas: tuple
    nonlinear: dict | None
    limits: Limits
    delays: dict
    load: float
    Ts: float | None
    computation_delay: bool
    record: list
    notes: list = field(default_factory=list)


def _drop_delays(g, zero: dict):
    t = as_tf(g)
    if t.is_delay_free or not (set(t.delay_names) & set(zero)):
        return t
    return TF._raw(t.num.substitute(zero), t.den.substitute(zero))


def _couples(plant: LinearModel, signal: str, input_col: int) -> bool:
    """Does ``signal`` respond instantly to input column ``input_col``?  (Relative to the
    row's scale: the algebraic-loop inverse leaves round-off where structure gives zero.)"""
    i = plant.index(signal)
    row = np.concatenate([plant.Lx[i], plant.Lr[i], plant.Ld[i]])
    scale = float(np.max(np.abs(row))) if row.size else 0.0
    return abs(float(plant.Lr[i, input_col])) > 1e-12 * max(scale, 1e-300)


def _family(system: CoupledSystem) -> str:
    return "fad" if system.extender.kind == "force" else "extender"


def _human_rows(system: CoupledSystem, replay: bool) -> tuple[dict, str]:
    h = system.human
    if replay:
        return {"f_eh": {"f_eh_recorded": 1.0}}, "f_eh_recorded"
    if h.equations is not None:
        rows = {}
        ren = lambda n: n if n in ("y_e", h.input_name) else HUMAN_PREFIX + n
        for name, terms in h.equations.items():
            rows[ren(name)] = {ren(src): g for src, g in terms.items()}
        rows["f_eh"] = {HUMAN_PREFIX + "F_e": 1.0}
        return rows, h.input_name
    S_h = h.S_h if not isinstance(h.S_h, TFMatrix) else h.S_h[0, 0]
    return {"f_eh": {"u_h": 1.0, "y_e": -S_h}}, "u_h"


def _environment(system: CoupledSystem):
    env = system.environment
    kind = env.kind
    p = env.params
    if kind == "lifted_mass":
        # inertia linear, gravity nonlinear: E_n(y) = m l^2 y'' + m g l cos(y)
        return TF([p["m"] * p["l"] ** 2, 0.0, 0.0]), {"kind": "gravity", "mgl": p["m"] * p["g"] * p["l"], "y0": p["y0"]}
    if kind == "contact":
        return as_tf(0.0), {"kind": "contact", "K": p["K"], "C": p["C"], "y_c": p["y_c"]}
    return (env.E_n if not isinstance(env.E_n, TFMatrix) else env.E_n[0, 0]), None


def build_sim_model(
    system: CoupledSystem,
    Ts: float | None = None,
    discretization: str = "zoh",
    prewarp_rad_s: float | None = None,
    computation_delay: bool = False,
    limits: Limits = Limits(),
    replay: bool = False,
    linear: bool = False,
    force_cut: bool = False,
    assembler=None,
) -> SimModel:
    """The :class:`SimModel` of a (SISO) coupled system.

    Parameters
    ----------
    Ts : float, optional
        Controller sample time (s); ``None`` for a continuous controller.
    discretization, prewarp_rad_s, computation_delay :
        Digital implementation (see :mod:`strongarm.sim.digital`).
    limits : Limits
        Command limits.
    replay : bool
        Drive the model by a recorded ``f_eh`` instead of the human model.
    linear : bool
        Use the linearised environment of the analyses (no one-sided contact, gravity
        linearised about ``y0``) instead of the nonlinear loads.
    force_cut : bool
        Cut the controller out even when it is continuous without limits (for analyses
        of the loop broken at the command).
    assembler : callable, optional
        Stands in for :func:`~strongarm.sim.assemble.assemble` (same arguments): the batch build
        (:mod:`strongarm.sim.vbuild`) records the equations of many samples and assembles them at once.
    """
    asm = assemble if assembler is None else assembler
    if system.n != 1:
        raise NotSupportedError("simulation is implemented for one degree of freedom", "simulation")
    family = _family(system)
    ext, comp = system.extender, system.compensators
    rows: dict[str, dict] = {}
    notes: list[str] = []
    E_sim, nonlinear = _environment(system)
    if linear:
        env = system.environment
        E_sim, nonlinear = (env.E_n if not isinstance(env.E_n, TFMatrix) else env.E_n[0, 0]), None
    if family == "extender":
        rows["y_e"] = {"u_e": ext.G_e[0, 0], "f_eh": ext.S_eh[0, 0], "f_en": ext.S_en[0, 0]}
        command = "u_e"
        ctrl = {"u_e": {"f_eh": comp.H1[0, 0], "f_en": comp.H2[0, 0]}}
    else:
        p = system.extender.params
        KA = system.compensators.params["KA"]
        rows["F"] = {"F_A": 1.0, "f_eh": 1.0, "f_en": 1.0}
        rows["v_e"] = {"F": TF([1.0], [p["M"], p["Kf"]])}
        rows["y_e"] = {"v_e": TF([1.0], [1.0, 0.0])}
        command = "F_A"
        ctrl = {"F_A": {"f_eh": KA - 1.0, "v_e": -p["Kd"], "y_e": -p["Kp"]}}
    if "v_e" not in rows:
        rows["v_e"] = {"y_e": S}
    hrows, human_input = _human_rows(system, replay)
    rows.update(hrows)
    # a delay whose value is zero is no delay: remove it from the equations (a zero-length delay
    # channel would need the current value of a signal that is being integrated)
    zero = {n: {} for n, v in system.delays.items() if v == 0.0}
    if zero:
        rows = {k: {src: _drop_delays(g, zero) for src, g in v.items()} for k, v in rows.items()}
    rows["f_en"] = {"f_ext": 1.0, "f_nl": 1.0, "y_e": -E_sim} if not E_sim.is_zero else {"f_ext": 1.0, "f_nl": 1.0}
    ctrl = {k: {s: g for s, g in v.items() if not as_tf(g).is_zero} for k, v in ctrl.items()}
    meas = tuple(sorted({s for v in ctrl.values() for s in v}))
    delay_names = tuple(sorted(n for n, v in system.delays.items() if v != 0.0))
    externals = [human_input, "f_ext", "f_nl"]
    cut = Ts is not None or limits.active or force_cut
    if not cut:
        plant = asm({**rows, **ctrl}, externals, delay_names)
        controller = None
        digital = None
    else:
        plant = asm(rows, externals + [command], delay_names)
        controller = asm(ctrl, list(meas))
        if controller.delayed:
            raise NotSupportedError("a controller with delays cannot be sampled here", "simulation")
        ci = plant.input_index(command)
        coupled = [m for m in meas if _couples(plant, m, ci)]
        if coupled and Ts is None and not force_cut:
            notes.append(
                "the measured " + ", ".join(coupled) + f" responds instantly to {command}: the continuous "
                "controller's algebraic loop through the command limits is solved at every evaluation"
            )
        if coupled and Ts is not None:
            notes.append(
                "the measured " + ", ".join(coupled) + f" responds instantly to {command}: each sample measures "
                f"before its command is applied (it sees the {command} held from the previous sample), so the "
                "sampled loop has no algebraic loop"
            )
        digital = None
        if Ts is not None:
            oi = controller.index(command)
            A, B = controller.Ax, controller.Br
            C, D = controller.Lx[oi : oi + 1], controller.Lr[oi : oi + 1]
            order = [controller.input_index(m) for m in meas]
            digital = discretize(A, B[:, order], C, D[:, order], Ts, discretization, prewarp_rad_s, meas, command)
            notes.append(
                f"digital controller: Ts = {Ts:g} s, {discretization}"
                + (f" prewarped at {prewarp_rad_s:g} rad/s" if prewarp_rad_s else "")
                + (", one-sample computation delay" if computation_delay else "")
            )
    if nonlinear is not None:
        for sig in ("y_e", "v_e"):
            if _couples(plant, sig, plant.input_index("f_nl")):
                raise ModelError(f"{sig} responds instantly to the nonlinear load: ill-posed", "simulation")
        notes.append(
            "nonlinear environment: one-sided contact" if nonlinear["kind"] == "contact"
            else "nonlinear environment: gravity m g l cos(y) (inertia m l^2 in the linear part)"
        )
    record = ["y_e", "v_e", "f_eh", "f_en", command]
    if human_input == "theta_vd":
        record.append(HUMAN_PREFIX + "theta_h")
    return SimModel(
        plant=plant,
        controller=controller,
        digital=digital,
        family=family,
        human_input=human_input,
        command=command,
        meas=meas,
        nonlinear=nonlinear,
        limits=limits,
        delays=dict(system.delays),
        # a lifted mass's gravity is the nonlinear f_nl here; its linear-analysis offset is not added again
        load=0.0 if (nonlinear is not None and nonlinear["kind"] == "gravity") else float(system.load),
        Ts=Ts,
        computation_delay=computation_delay,
        record=record,
        notes=notes,
    )
