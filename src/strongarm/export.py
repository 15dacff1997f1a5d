"""From a config to C: the discretised controller and its supervisor settings.

``export_c(cfg, rate_hz, outdir)`` writes ``strongarm_design.h`` (the
coefficients, limits and supervisor parameters as ``#define``s) and
``strongarm_design.c`` (``int strongarm_design_config(sa_config_t *cfg)``,
which fills a runtime configuration from the header and validates it).  Both
compile with the runtime (``runtime/include``, ``runtime/src``); the C file
also holds a small demo ``main`` behind ``-DSTRONGARM_DESIGN_DEMO``.

The coefficients are those the simulator runs: the controller rows of
:func:`strongarm.sim.model.build_sim_model` at ``Ts = 1/rate_hz``, discretised
by :func:`strongarm.sim.digital.discretize` with the config's
``[simulation]`` discretisation (``zoh`` or ``tustin`` with its prewarp).

* Extenders (``u_e = H1 f_eh + H2 f_en``): ``SA_LAW_STATESPACE`` with the
  discrete ``(Ad, Bd, Cd, Dd)`` placed on the runtime's law inputs
  ``[f_eh, f_en, y, v]`` (unused columns zero); the runtime's update order is
  the simulator's (``u = Cd x + Dd m``, then ``x = Ad x + Bd m``).
* Force augmenting device (``F_A = (K_A - 1) f_eh - K_d v - K_p y``):
  ``SA_LAW_FORCE_AUGMENT`` with ``k_a, k_d, k_p`` of the config and ``f_ff = 0``
  (the analysed law has no feedforward); export checks that this is exactly the
  discretised (static) controller.

Refused (a :class:`~strongarm.errors.StrongarmError` naming the field): more
than 16 controller states, a controller input the runtime does not measure
(only ``f_eh, f_en, y_e, v_e``), a command kind with no safe law the runtime can
express, a sampled closed loop that diverges on the config's own manoeuvre,
and anything ``sa_config_validate`` refuses (the error names the ``sa_config_t``
field).

Supervisor values and where they come from (the header says it per field):

``[config]``
    ``u_min, u_max, u_rate_max`` from ``[simulation.limits]`` when given.
``[design]``
    law, command kind and safe law from the model: velocity command -> stop
    (all safe coefficients 0); position command (``G_e(0) = 1``) -> hold the
    latched position (``safe_cy = 1``); force command -> ``safe_c0 = W`` (the
    weight the design carries, ``-load``), damping ``safe_cv = -max(K_d, M / 0.1 s)``
    (explicit, never derived from a stiffness).  ``f_lp_order = 0``: the analysed
    loop has no sensor low-pass, and adding one adds phase lag the stability
    analysis did not see.  ``v_source`` measured (the design feeds back the
    measured velocity; Part I/II have tachometers), ``f_en_sensor`` present iff
    the law uses ``f_en``.
``[default]``
    the runtime's generic defaults (``sa_config_init``) scaled to the rate:
    ``deadline_tol_s = Ts/2``, ``watchdog_timeout_s = 10 Ts``, ``stale_max = 3``,
    ``counter_jump_max = 3``, ramps 50 ms (safe) / 100 ms (engage), release after
    100 ms (a push-pull task crosses zero force: 30 ms released Part I's periodic push at every
    crossing), engage after 20 ms, ``sat_time_s = 0.2``, ``stuck_samples =
    enc_frozen_samples = 50``, ``tare_samples = 200``, no tare on activation
    (nobody may touch the handle during a tare: the integrator requests it),
    no gravity offset and no bias (the config has none), no load check (the
    config has no payload that could be dropped).
``[envelope]`` -- REVIEW before use
    device limits the config does not state, derived from its own simulated
    manoeuvre at this rate (``[simulation]`` input, 10 s or its duration), so
    that the nominal manoeuvre is fault-free.  With ``P`` = peak ``|x|``, ``R`` =
    peak change per sample, ``[lo, hi]`` = range of ``x``, ``w = max(hi - lo, 0.1 P)``:
    position limits ``[lo - w, hi + w]``, raw range ``[lo - 3w, hi + 3w]``;
    velocity and force limits ``2 P``, raw ranges ``4 P``; command limits
    ``[lo - w, hi + w]``; command rate ``max(10 R / Ts, (u_max - u_min) / safe_ramp_s)``
    (so no safe or engage ramp is ever rate limited); spikes ``1.5 max(10 R, P)``
    (letting go of the handle is not a glitch); release ``0.02 P(f_eh)``,
    engage ``0.05 P(f_eh)``; stuck/frozen motion evidence ``0.1 P(v)``; tare at
    rest ``0.05 P(v)``; ``law_state_max = 100 P(x_law)``.  These are not the
    device's physical limits: replace them (``overrides``) before the device
    carries a person.
``[override]``
    a value given in ``overrides`` (any ``sa_config_t`` scalar field by name).
"""

from __future__ import annotations

import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import __version__
from . import runtime as rt
from .errors import ConfigError, ModelError, NotSupportedError

__all__ = ["Design", "design_from_config", "export_c", "header_text", "source_text", "config_hashes",
           "HEADER_NAME", "SOURCE_NAME", "LAW_INPUT_OF"]

HEADER_NAME = "strongarm_design.h"
SOURCE_NAME = "strongarm_design.c"
# simulator signal -> runtime law input column ([f_eh, f_en, y, v])
LAW_INPUT_OF = {"f_eh": 0, "f_en": 1, "y_e": 2, "v_e": 3}

_DOC = {
    "dt_s": "sample period, s (1 / rate)",
    "deadline_tol_s": "DEADLINE when the step interval exceeds dt + this",
    "watchdog_timeout_s": "WATCHDOG when sa_step has not run for this long",
    "f_lp_cutoff_hz": "force low-pass cutoff (unused with f_lp_order 0)",
    "v_est_cutoff_hz": "velocity-estimate low-pass (estimate feeds the black box and tare check)",
    "tare_v_max": "|v| allowed during a tare",
    "f_eh_bias": "human force bias before any tare",
    "f_en_bias": "environment force bias before any tare",
    "grav_c0": "handle gravity offset on f_eh (constant)",
    "grav_ccos": "handle gravity offset on f_eh (x cos y)",
    "k_a": "force augmenting factor K_A",
    "k_d": "K_d (velocity feedback)",
    "k_p": "K_p (position feedback)",
    "f_ff": "constant feedforward (the analysed law has none)",
    "law_state_max": "|law state| above this -> LAW fault",
    "u_min": "command lower limit",
    "u_max": "command upper limit",
    "u_rate_max": "command rate limit, units/s",
    "sat_time_s": "clamped this long -> CMD_SATURATED",
    "safe_c0": "safe/rest law constant",
    "safe_cy": "safe/rest law x latched position",
    "safe_cv": "safe/rest law x velocity (explicit damping)",
    "safe_cen": "safe/rest law x sensed load",
    "safe_ramp_s": "ramp to the safe/rest law",
    "engage_ramp_s": "ramp from the rest law to the control law",
    "release_force": "|f_eh| below this ... -> RELEASED",
    "release_time_s": "... for this long",
    "engage_force": "|f_eh| at least this ... -> ACTIVE",
    "engage_time_s": "... for this long",
    "load_on_force": "load tracking (unused with load_check 0)",
    "load_on_time_s": "load tracking (unused with load_check 0)",
    "load_lost_force": "load tracking (unused with load_check 0)",
    "load_drop_time_s": "load tracking (unused with load_check 0)",
    "f_eh_limit": "|f_eh| limit",
    "f_en_limit": "|f_en| limit",
    "y_min": "position lower limit",
    "y_max": "position upper limit",
    "v_limit": "|v| limit",
    "f_eh_raw_min": "f_eh sensor range",
    "f_eh_raw_max": "f_eh sensor range",
    "f_en_raw_min": "f_en sensor range",
    "f_en_raw_max": "f_en sensor range",
    "y_raw_min": "encoder range",
    "y_raw_max": "encoder range",
    "v_raw_min": "velocity sensor range",
    "v_raw_max": "velocity sensor range",
    "f_eh_spike": "max |f_eh| change per sample",
    "f_en_spike": "max |f_en| change per sample",
    "y_spike": "max |y| change per sample",
    "v_spike": "max |v| change per sample",
    "stuck_v_min": "|v| counted as motion for the stuck-force check",
    "enc_v_min": "|v| counted as motion for the frozen-encoder check",
    "law": "control law",
    "cmd_kind": "command kind",
    "v_source": "velocity source",
    "f_en_sensor": "environment force sensor",
    "f_lp_order": "force low-pass order (0 = off: the analysed loop has none)",
    "tare_samples": "samples averaged by a tare",
    "tare_on_activate": "tare mask on activation (0: the integrator requests tares)",
    "load_check": "LOAD_LOST detection (0: no payload in the design)",
    "stuck_samples": "identical force samples while moving -> STUCK_FORCE",
    "enc_frozen_samples": "identical positions while moving -> ENCODER_FROZEN",
    "stale_max": "stale/absent ticks tolerated",
    "counter_jump_max": "sample counter advance above this -> SAMPLES_LOST",
}
_ENUMS = {
    "law": {1: "SA_LAW_EXTENDER_SOS", 2: "SA_LAW_FORCE_AUGMENT", 3: "SA_LAW_STATESPACE"},
    "cmd_kind": {1: "SA_CMD_VELOCITY", 2: "SA_CMD_POSITION", 3: "SA_CMD_FORCE"},
    "v_source": {1: "SA_VSRC_MEASURED", 2: "SA_VSRC_ESTIMATED"},
    "f_en_sensor": {0: "SA_SENSOR_ABSENT", 1: "SA_SENSOR_PRESENT"},
}
_UNSIGNED = {"tare_on_activate", "counter_jump_max"}


@dataclass
class Design:
    """A controller ready for the runtime: coefficients, supervisor values, provenance.

    Attributes
    ----------
    fields : dict
        Every scalar ``sa_config_t`` field (``runtime.CONFIG_DOUBLES`` and
        ``CONFIG_INTS``) -> value.
    origin : dict
        Field -> one of ``config, design, default, envelope, override``.
    ss : tuple or None
        ``(A, B, C, D)`` as nested lists on the law inputs ``[f_eh, f_en, y, v]``
        (``SA_LAW_STATESPACE``), else ``None``.
    digital : strongarm.sim.digital.DiscreteController
        The simulator's discretisation these coefficients come from.
    model : strongarm.sim.model.SimModel
    meas : tuple of str
        The controller's measured signals (simulator names).
    law_text : str
        The continuous law, for the header.
    meta : dict
        ``source, title, version, config_sha256, file_sha256, rate_hz, Ts,
        discretization, prewarp_rad_s, variant, sets``.
    nominal : dict
        Peaks of the nominal manoeuvre the envelope values come from.
    u_initial : float
        The nominal run's command at t = 0 (its equilibrium).
    notes : list of str
    """

    fields: dict
    origin: dict
    ss: tuple | None
    digital: object
    model: object
    meas: tuple
    law_text: str
    meta: dict
    nominal: dict = field(default_factory=dict)
    u_initial: float = 0.0
    notes: list = field(default_factory=list)

    def runtime_config(self, overrides: dict | None = None) -> "rt.Config":
        """The ctypes :class:`~strongarm.runtime.Config` of this design (validated by the library)."""
        vals = dict(self.fields)
        if overrides:
            vals.update(overrides)
        if self.ss is not None:
            A, B, Cm, D = self.ss
            vals["ss"] = {"a": A, "b": B, "c": Cm, "d": D}
        cfg = rt.config_from_dict(vals)
        rt.validate_config(cfg)
        return cfg

    @property
    def review(self) -> list[str]:
        """The fields whose value is an ``[envelope]`` estimate, to be replaced by the device's limits."""
        return [k for k, o in self.origin.items() if o == "envelope"]


# ----------------------------------------------------------------- helpers
def _load(cfg):
    from .config import LoadedConfig, load_config

    if isinstance(cfg, LoadedConfig):
        return cfg
    if isinstance(cfg, (str, Path)):
        return load_config(cfg)
    raise ConfigError(f"expected a loaded config or a path, got {type(cfg).__name__}", "config")


def config_hashes(cfg) -> tuple[str, str]:
    """``(sha256 of the validated raw mapping as canonical JSON, sha256 of the file bytes)``."""
    canon = json.dumps(cfg.raw, sort_keys=True, separators=(",", ":"), default=repr).encode()
    try:
        fbytes = Path(cfg.source).read_bytes()
        fh = hashlib.sha256(fbytes).hexdigest()
    except OSError:
        fh = "unavailable"
    return hashlib.sha256(canon).hexdigest(), fh


def _rate(rate_hz) -> float:
    try:
        r = float(rate_hz)
    except (TypeError, ValueError):
        raise ConfigError(f"must be a number, got {rate_hz!r}", "--rate") from None
    if not (math.isfinite(r) and 1.0 <= r <= 1e5):
        raise ConfigError(f"must be between 1 and 100000 Hz (the runtime's dt is 1e-5 .. 1 s), got {rate_hz!r}",
                          "--rate")
    return r


def _peak(x) -> float:
    return float(np.max(np.abs(x))) if len(x) else 0.0


def _rstep(x) -> float:
    return float(np.max(np.abs(np.diff(x)))) if len(x) > 1 else 0.0


def _round3(x: float, up: bool) -> float:
    """``x`` rounded to 3 significant digits, up (result >= x) or down (result <= x): stable header text."""
    if x == 0.0 or not math.isfinite(x):
        return x
    e = math.floor(math.log10(abs(x))) - 2
    q = 10.0 ** e
    m = math.ceil(x / q - 1e-9) if up else math.floor(x / q + 1e-9)
    v = float(f"{m * q:.3g}")
    for _ in range(4):  # guard against the representation of m * q
        if (up and v < x) or (not up and v > x):
            m = m + 1 if up else m - 1
            v = float(f"{m * q:.3g}")
    return v


def _nice_up(x: float) -> float:
    return _round3(x, True)


def _lo(x: float) -> float:
    """A lower bound rounded outward (down)."""
    return _round3(x, False)


def _hi(x: float) -> float:
    """An upper bound rounded outward (up)."""
    return _round3(x, True)


def _law_text(model, system) -> str:
    if model.family == "fad":
        return "F_A = (K_A - 1) f_eh - K_d v_e - K_p y_e   (Gadi et al. eq. 8)"
    comp = system.compensators
    return f"u_e = H1 f_eh + H2 f_en,  H1 = {comp.H1[0, 0]},  H2 = {comp.H2[0, 0]}"


def _cmd_kind(system, model) -> int:
    kind = system.extender.kind
    if model.family == "fad" or kind == "force":
        return rt.CMD_FORCE
    if kind == "velocity":
        return rt.CMD_VELOCITY
    if kind == "position":
        return rt.CMD_POSITION
    g0 = system.extender.G_e[0, 0].dcgain()
    if not math.isfinite(g0):
        return rt.CMD_VELOCITY  # G_e integrates the command: u = 0 stops the device
    if abs(g0 - 1.0) <= 1e-9:
        return rt.CMD_POSITION  # unit DC gain: u = y holds the position
    raise NotSupportedError(
        f"G_e(0) = {g0:g}: neither a velocity command (pole at 0) nor a position command (G_e(0) = 1); "
        "the runtime has no safe law for it", "extender.G_e",
    )


# ------------------------------------------------------------ the design
def design_from_config(cfg, rate_hz: float = 1000.0, overrides: dict | None = None,
                       duration: float | None = None) -> Design:
    """The runtime design of a config at ``rate_hz`` (see the module docstring).

    Parameters
    ----------
    cfg : LoadedConfig or path
    rate_hz : float
        Controller rate (Hz); ``Ts = 1 / rate_hz``.
    overrides : dict, optional
        ``sa_config_t`` scalar field -> value, applied last (origin ``override``).
    duration : float, optional
        Length of the envelope run (default: the config's ``[simulation] duration``).
    """
    from .config import build_system
    from .sim.engine import simulate
    from .sim.run import config_input, config_load, config_model, dividing_step, settings
    from .sim.summary import Reference, summarize

    cfg = _load(cfg)
    rate = _rate(rate_hz)
    Ts = 1.0 / rate
    st = settings(cfg)
    system = build_system(cfg)
    model = config_model(cfg, Ts, system=system)
    L = st["limits"]  # the config's command limits, also the runtime's u_min, u_max, u_rate_max
    dig = model.digital
    meas = tuple(model.meas)
    for m in meas:
        if m not in LAW_INPUT_OF:
            raise NotSupportedError(
                f"the controller measures {m!r}; the runtime's law inputs are f_eh, f_en, y_e, v_e", "compensator")
    n = dig.Ad.shape[0]
    if n > rt.MAX_STATES:
        raise NotSupportedError(f"the discretised controller has {n} states; the runtime holds at most "
                                f"{rt.MAX_STATES}", "compensator")
    for M, nm in ((dig.Ad, "Ad"), (dig.Bd, "Bd"), (dig.Cd, "Cd"), (dig.Dd, "Dd")):
        if not np.all(np.isfinite(M)):
            raise ModelError(f"the discretised controller's {nm} is not finite", "simulation.discretization")
    cmd_kind = _cmd_kind(system, model)
    notes: list[str] = []
    F: dict = {}
    O: dict = {}

    def put(name, value, origin):
        F[name] = value
        O[name] = origin

    uses_fen = "f_en" in meas
    # ---- law
    ss = None
    if model.family == "fad":
        p = system.extender.params
        c = cfg.model.controller
        want = {"f_eh": c.KA - 1.0, "v_e": -c.Kd, "y_e": -c.Kp}
        got = {m: float(dig.Dd[0, i]) for i, m in enumerate(meas)}
        if n != 0 or set(got) - set(want) or \
                any(abs(got.get(k, 0.0) - v) > 1e-15 * max(1.0, abs(v)) for k, v in want.items()):
            raise ModelError(f"the discretised controller {got} is not the force augmenting law {want}", "controller")
        put("law", rt.LAW_FORCE_AUGMENT, "design")
        put("k_a", float(c.KA), "design")
        put("k_d", float(c.Kd), "design")
        put("k_p", float(c.Kp), "design")
        put("f_ff", 0.0, "design")
        mass = float(p["M"])
    else:
        put("law", rt.LAW_STATESPACE, "design")
        cols = [LAW_INPUT_OF[m] for m in meas]
        B = np.zeros((n, rt.LAW_INPUTS))
        D = np.zeros((1, rt.LAW_INPUTS))
        B[:, cols] = dig.Bd
        D[:, cols] = dig.Dd
        ss = (dig.Ad.tolist(), B.tolist(), dig.Cd.tolist(), D.tolist())
        for k, v in (("k_a", 1.0), ("k_d", 0.0), ("k_p", 0.0), ("f_ff", 0.0)):
            put(k, v, "design")  # unused by a state-space law; finite so the header is complete
        mass = None
    put("cmd_kind", cmd_kind, "design")
    put("v_source", rt.VSRC_MEASURED, "design")
    put("f_en_sensor", rt.SENSOR_PRESENT if uses_fen else rt.SENSOR_ABSENT, "design")
    put("f_lp_order", 0, "design")
    put("f_lp_cutoff_hz", min(20.0, 0.1 * rate), "default")
    put("v_est_cutoff_hz", min(30.0, 0.1 * rate), "default")
    # ---- timing and generic defaults
    put("dt_s", Ts, "default")
    put("deadline_tol_s", 0.5 * Ts, "default")
    put("watchdog_timeout_s", 10.0 * Ts, "default")
    put("stale_max", 3, "default")
    put("counter_jump_max", 3, "default")
    put("tare_samples", 200, "default")
    put("tare_on_activate", 0, "default")
    put("f_eh_bias", 0.0, "default")
    put("f_en_bias", 0.0, "default")
    put("grav_c0", 0.0, "default")
    put("grav_ccos", 0.0, "default")
    put("sat_time_s", max(0.2, Ts), "default")
    put("safe_ramp_s", max(0.05, Ts), "default")
    put("engage_ramp_s", max(0.1, Ts), "default")
    put("release_time_s", max(0.1, Ts), "default")
    put("engage_time_s", max(0.02, Ts), "default")
    put("stuck_samples", 50, "default")
    put("enc_frozen_samples", 50, "default")
    put("load_check", 0, "default")
    # ---- the nominal manoeuvre at this rate
    dur = st["duration"] if duration is None else float(duration)
    # the sampled loop must be stable: by the eigenvalues of the discrete closed loop (exact when the
    # plant is delay-free, the lifted delay line with its error estimate otherwise), and on the
    # config's own manoeuvre
    from .analysis.sampled import sampled_stability

    try:
        sres = sampled_stability(system, Ts, st["discretization"], st["prewarp_rad_s"], st["computation_delay"],
                                 margins=False)
    except NotSupportedError as e:  # e.g. a delay line too long at this rate: the simulation alone decides
        sres = None
        notes.append(f"sampled-loop eigenvalues not computed ({e.message}); stability checked by simulation only")
    if sres is not None:
        if not sres.stable:
            raise ModelError(
                f"the sampled closed loop is unstable at {rate:g} Hz (|z| = {sres.spectral_radius:.6g}, equivalent "
                f"root {sres.rightmost_root.real:.4g}{sres.rightmost_root.imag:+.4g}j); no controller is exported for it "
                "(see strongarm analyze --rate)", "--rate")
    # the config's own manoeuvre at this rate, on the model above (what simulate --Ts runs)
    result = simulate(model, config_input(cfg), config_load(cfg), duration=dur, dt=dividing_step(Ts, st["dt"]),
                      initial=st["initial"])
    # the run's verdict, cross-checked with the sampled loop's eigenvalues where they exist (a run too
    # short to show a slow decay then follows them; with delays the run alone decides)
    linear = model.nonlinear is None and not model.limits.active
    ref = None if (sres is None or not linear) else Reference(complex(sres.rightmost_root), bool(sres.stable), "sampled-loop eigenvalues")
    bounded = summarize(result, reference=ref).get("verdict")
    if bounded is not True:
        why = "diverges" if bounded is False else "could not be shown bounded"
        raise ModelError(f"the sampled closed loop {why} on the config's own manoeuvre at {rate:g} Hz; "
                         "no controller is exported for it (see strongarm simulate --Ts and analyze --rate)", "--rate")
    ratio = int(round(Ts / result.dt))
    sig = {k: np.asarray(v)[::ratio] for k, v in result.signals.items()}
    if not all(np.all(np.isfinite(v)) for v in sig.values()):
        raise ModelError(f"the config's manoeuvre at {rate:g} Hz gives non-finite signals", "--rate")
    u = sig[model.command]
    y, v, feh, fen = sig["y_e"], sig["v_e"], sig["f_eh"], sig["f_en"]
    # law states along the run (the simulator's discretisation on its own measurements)
    xs_peak = 0.0
    if n:
        mm = np.column_stack([sig[m] for m in meas])
        x = np.zeros((1, n))
        for k in range(mm.shape[0]):
            _, x = dig.step(x, mm[k : k + 1])
            xs_peak = max(xs_peak, float(np.max(np.abs(x))))
    nominal = {"y": (float(y.min()), float(y.max())), "v_peak": _peak(v), "f_eh_peak": _peak(feh),
               "f_en_peak": _peak(fen), "u": (float(u.min()), float(u.max())), "u_step": _rstep(u),
               "law_state_peak": xs_peak, "duration_s": dur}

    def band(x):
        lo, hi = float(np.min(x)), float(np.max(x))
        w = max(hi - lo, 0.1 * _peak(x))
        if w == 0.0:
            w = 1.0
            notes.append("a signal is identically zero in the nominal run: its envelope uses a unit margin (REVIEW)")
        return lo, hi, w

    def sym(P, k):
        return _nice_up(k * P) if P > 0 else float(k)

    ylo, yhi, yw = band(y)
    put("y_min", _lo(ylo - yw), "envelope")
    put("y_max", _hi(yhi + yw), "envelope")
    put("y_raw_min", _lo(ylo - 3 * yw), "envelope")
    put("y_raw_max", _hi(yhi + 3 * yw), "envelope")
    Pv, Pf, Pn = _peak(v), _peak(feh), _peak(fen)
    put("v_limit", sym(Pv, 2), "envelope")
    put("v_raw_min", -sym(Pv, 4), "envelope")
    put("v_raw_max", sym(Pv, 4), "envelope")
    put("f_eh_limit", sym(Pf, 2), "envelope")
    put("f_eh_raw_min", -sym(Pf, 4), "envelope")
    put("f_eh_raw_max", sym(Pf, 4), "envelope")
    put("f_en_limit", sym(Pn, 2), "envelope" if uses_fen else "default")
    put("f_en_raw_min", -sym(Pn, 4), "envelope" if uses_fen else "default")
    put("f_en_raw_max", sym(Pn, 4), "envelope" if uses_fen else "default")

    def spike(x):
        s = 1.5 * max(10.0 * _rstep(x), _peak(x))
        return _nice_up(s) if s > 0 else 1.0

    put("f_eh_spike", spike(feh), "envelope")
    put("f_en_spike", spike(fen), "envelope" if uses_fen else "default")
    put("y_spike", _nice_up(10.0 * _rstep(y)) if _rstep(y) > 0 else _nice_up(yw), "envelope")
    put("v_spike", _nice_up(10.0 * _rstep(v)) if _rstep(v) > 0 else sym(Pv, 1), "envelope")
    put("release_force", _nice_up(0.02 * Pf) if Pf > 0 else 0.02, "envelope")
    put("engage_force", _nice_up(0.05 * Pf) if Pf > 0 else 0.05, "envelope")
    if not F["engage_force"] > F["release_force"]:
        put("engage_force", _nice_up(2.0 * F["release_force"]), "envelope")
    put("stuck_v_min", _nice_up(0.1 * Pv) if Pv > 0 else 1.0, "envelope")
    put("enc_v_min", _nice_up(0.1 * Pv) if Pv > 0 else 1.0, "envelope")
    put("tare_v_max", _nice_up(0.05 * Pv) if Pv > 0 else 1.0, "envelope")
    put("law_state_max", _nice_up(100.0 * xs_peak) if xs_peak > 0 else 1e6, "envelope" if n else "default")
    for k, val in (("load_on_force", 2.0), ("load_on_time_s", max(0.05, Ts)), ("load_lost_force", 1.0),
                   ("load_drop_time_s", max(0.1, Ts))):
        put(k, val, "default")  # unused with load_check 0
    # ---- command limits and safe law
    if L.command_min is not None:
        put("u_min", float(L.command_min), "config")
    if L.command_max is not None:
        put("u_max", float(L.command_max), "config")
    ulo, uhi, uw = band(u)
    if "u_min" not in F:
        put("u_min", _lo(ulo - uw), "envelope")
    if "u_max" not in F:
        put("u_max", _hi(uhi + uw), "envelope")
    if cmd_kind == rt.CMD_VELOCITY:
        safe = (0.0, 0.0, 0.0, 0.0)
    elif cmd_kind == rt.CMD_POSITION:
        safe = (0.0, 1.0, 0.0, 0.0)
    else:
        W = -float(system.load)
        b_safe = _nice_up(max(float(cfg.model.controller.Kd), mass / 0.1))
        safe = (W, 0.0, -b_safe, 0.0)
        notes.append(f"safe law: hold the weight W = {W:g} with damping {b_safe:g} (max(K_d, M / 0.1 s))")
    # the safe law's constant command must lie inside the envelope limits (a velocity command that
    # stays positive through the manoeuvre, e.g. holding a lifted mass, still stops at 0)
    c0 = safe[0]
    if not (F["u_min"] <= c0 <= F["u_max"]):
        if O["u_min"] == "envelope":
            put("u_min", _lo(min(F["u_min"], c0 - uw)), "envelope")
        if O["u_max"] == "envelope":
            put("u_max", _hi(max(F["u_max"], c0 + uw)), "envelope")
    for k, val in zip(("safe_c0", "safe_cy", "safe_cv", "safe_cen"), safe):
        put(k, val, "design")
    if L.rate_max is not None:
        put("u_rate_max", float(L.rate_max), "config")
    else:
        r_need = (F["u_max"] - F["u_min"]) / F["safe_ramp_s"]
        put("u_rate_max", _nice_up(max(10.0 * _rstep(u) / Ts, r_need)), "envelope")
    if st["computation_delay"]:
        notes.append("the config assumes a one-sample computation delay; the runtime computes the command in the "
                     "same tick: the delay is the I/O timing of the integration")
    # ---- the config's [runtime] table (the device's own limits), then the caller's overrides
    known = set(rt.CONFIG_DOUBLES) | {nm for nm, _ in rt.CONFIG_INTS}
    for origin, values, where in (("config", cfg.model.runtime, "runtime."), ("override", overrides or {}, "")):
        for k, val in values.items():
            if k not in known:
                raise ConfigError(f"unknown runtime field; known: {', '.join(sorted(known))}", where + k)
            if O.get(k) == "design":
                raise ConfigError("is part of the designed control law, which comes from the config; "
                                  "change the config (or --set) instead", where + k)
            if k == "dt_s":
                raise ConfigError("the sample time follows the controller rate; use --rate", where + k)
            if isinstance(val, bool) or not isinstance(val, (int, float)) or not math.isfinite(float(val)):
                raise ConfigError(f"must be a finite number, got {val!r}", where + k)
            put(k, val, origin)
    order = list(rt.CONFIG_DOUBLES) + [nm for nm, _ in rt.CONFIG_INTS]
    missing = [k for k in order if k not in F]
    if missing:  # pragma: no cover - every field is set above
        raise ModelError(f"internal: fields not set: {missing}", "export")
    F = {k: F[k] for k in order}
    O = {k: O[k] for k in order}
    h_canon, h_file = config_hashes(cfg)
    meta = dict(source=str(Path(cfg.source).resolve()), title=cfg.model.title, version=__version__,
                config_sha256=h_canon, file_sha256=h_file, rate_hz=rate, Ts=Ts,
                discretization=st["discretization"], prewarp_rad_s=st["prewarp_rad_s"], variant=cfg.variant,
                sets=tuple(str(s) for s in cfg.sets), units=cfg.model.units)
    design = Design(fields=F, origin=O, ss=ss, digital=dig, model=model, meas=meas,
                    law_text=_law_text(model, system), meta=meta, nominal=nominal, u_initial=float(u[0]),
                    notes=notes)
    design.runtime_config()  # sa_config_validate: refuses what the runtime cannot run, naming the field
    return design


# --------------------------------------------------------------- C text
def _c(x) -> str:
    """A double as C source that parses back to the same double (repr is shortest round-trip)."""
    x = float(x)
    if not math.isfinite(x):
        raise ModelError(f"non-finite coefficient {x!r}", "export")
    s = repr(x)
    if "e" not in s and "." not in s:
        s += ".0"
    return f"({s})" if s.startswith("-") else s


def _matrix(M) -> str:
    rows = ["{ " + ", ".join(_c(v) for v in r) + " }" for r in M]
    return "{ \\\n    " + ", \\\n    ".join(rows) + " }"


def _int_text(name, value) -> str:
    if name in _ENUMS:
        return _ENUMS[name][int(value)]
    return f"{int(value)}u" if name in _UNSIGNED else str(int(value))


def header_text(design: Design) -> str:
    """The text of ``strongarm_design.h``."""
    m = design.meta
    d = design.digital
    ints = {nm for nm, _ in rt.CONFIG_INTS}
    review = design.review
    lines = [
        f"/* {HEADER_NAME} -- GENERATED by strongarm {m['version']} (strongarm export-c); do not edit.",
        " *",
        f" * config      : {m['source']}",
        f" * title       : {m['title']}",
        f" * variant/set : {m['variant'] or '-'} / {' '.join(m['sets']) or '-'}",
        f" * config hash : sha256 {m['config_sha256']} (canonical JSON of the validated config)",
        f" * file hash   : sha256 {m['file_sha256']}",
        f" * units       : {m['units'] or '-'}",
        f" * rate        : {m['rate_hz']:g} Hz (Ts = {m['Ts']:g} s), discretisation {m['discretization']}"
        + (f" prewarped at {m['prewarp_rad_s']:g} rad/s" if m["prewarp_rad_s"] else ""),
        " *               (strongarm.sim.digital.discretize of the controller rows of sim.model.build_sim_model:",
        " *               the coefficients the simulator runs)",
        f" * law         : {design.law_text}",
        f" * measured    : {', '.join(design.meas)} -> runtime law inputs [f_eh, f_en, y, v]",
        " *",
        " * Origin of each value: [config] the config's [simulation.limits]; [design] the controller/device;",
        " * [default] generic runtime defaults at this rate; [override] given to export-c;",
        " * [envelope] REVIEW BEFORE USE: derived from the config's own simulated manoeuvre (k x its peaks, see",
        " * strongarm.export) so that the nominal manoeuvre is fault-free -- NOT the device's physical limits.",
        f" * {len(review)} value(s) to review: {' '.join(review) or 'none'}",
    ]
    for note in design.notes:
        lines.append(f" * note: {note}")
    lines += [
        " *",
        " * Compile with the runtime and WITHOUT floating-point contraction (no FMA), or the command is no",
        " * longer the simulated one to the last bit:",
        " *   cc -std=c99 -O2 -ffp-contract=off -I<strongarm>/runtime/include -c strongarm_design.c",
        " */",
        "#ifndef STRONGARM_DESIGN_H",
        "#define STRONGARM_DESIGN_H",
        "",
        '#include "strongarm_rt/strongarm_rt.h"',
        "",
        f'#define SA_DESIGN_STRONGARM_VERSION "{m["version"]}"',
        f'#define SA_DESIGN_CONFIG_SHA256 "{m["config_sha256"]}"',
        f"#define SA_DESIGN_RATE_HZ {_c(m['rate_hz'])}",
        f'#define SA_DESIGN_REVIEW "{" ".join(review)}"',
        f"#define SA_DESIGN_N_REVIEW {len(review)}",
        "/* the nominal run's command at t = 0 (a valid u_initial for sa_activate at that state) */",
        f"#define SA_DESIGN_U_NOMINAL_START {_c(design.u_initial)}",
        "",
    ]
    if design.ss is not None:
        A, B, Cm, D = design.ss
        n = len(A)
        lines += [
            "/* control law: discrete state space, u = C x + D m; x <- A x + B m, with m = [f_eh, f_en, y, v] */",
            f"#define SA_DESIGN_SS_N_STATES {n}",
        ]
        if n:
            lines += [f"#define SA_DESIGN_SS_A {_matrix(A)}", f"#define SA_DESIGN_SS_B {_matrix(B)}",
                      f"#define SA_DESIGN_SS_C {_matrix(Cm)}"]
        lines += [f"#define SA_DESIGN_SS_D {_matrix(D)}", ""]
        lines.append(f"/* (continuous controller realised by strongarm.sim.assemble, {d.method} at Ts = {d.Ts:g} s) */")
        lines.append("")
    lines.append("/* sa_config_t fields */")
    for k, v in design.fields.items():
        val = _int_text(k, v) if k in ints else _c(v)
        tag = f"[{design.origin[k]}]"
        lines.append(f"#define SA_DESIGN_{k.upper():<22} {val:<26} /* {tag:<10} {_DOC.get(k, '')} */")
    lines += ["", "/* fills *cfg from this header (sa_config_init first); returns sa_config_validate(cfg) */",
              "int strongarm_design_config(sa_config_t *cfg);", "", "#endif /* STRONGARM_DESIGN_H */", ""]
    return "\n".join(lines)


def source_text(design: Design) -> str:
    """The text of ``strongarm_design.c``."""
    m = design.meta
    lines = [
        f"/* {SOURCE_NAME} -- GENERATED by strongarm {m['version']} (strongarm export-c); do not edit.",
        f" * Fills an sa_config_t from {HEADER_NAME} ({m['title']}, {m['rate_hz']:g} Hz).",
        " *   cc -std=c99 -O2 -ffp-contract=off -I<strongarm>/runtime/include -c strongarm_design.c",
        " * Demo (configure, activate, one step): compile this file with -DSTRONGARM_DESIGN_DEMO together with",
        " * the runtime's sources (every .c file of <strongarm>/runtime/src), the same flags and -lm, and run it.",
        " */",
        f'#include "{HEADER_NAME}"',
        "",
        "int strongarm_design_config(sa_config_t *cfg)",
        "{",
        "    int rc = sa_config_init(cfg);",
        "    if (rc != SA_OK) return rc;",
    ]
    for k in design.fields:
        lines.append(f"    cfg->{k} = SA_DESIGN_{k.upper()};")
    if design.ss is not None:
        n = len(design.ss[0])
        lines += [
            "    {",
            "        int32_t i, j;",
        ]
        if n:
            lines += [
                "        static const double a[SA_DESIGN_SS_N_STATES][SA_DESIGN_SS_N_STATES] = SA_DESIGN_SS_A;",
                "        static const double b[SA_DESIGN_SS_N_STATES][SA_LAW_INPUTS] = SA_DESIGN_SS_B;",
                "        static const double c[1][SA_DESIGN_SS_N_STATES] = SA_DESIGN_SS_C;",
            ]
        lines += [
            "        static const double d[1][SA_LAW_INPUTS] = SA_DESIGN_SS_D;",
            "        cfg->ss.n_states = SA_DESIGN_SS_N_STATES;",
            "        cfg->ss.n_inputs = SA_LAW_INPUTS;",
            "        cfg->ss.n_outputs = 1;",
        ]
        if n:
            lines += [
                "        for (i = 0; i < SA_DESIGN_SS_N_STATES; ++i) {",
                "            for (j = 0; j < SA_DESIGN_SS_N_STATES; ++j) cfg->ss.a[i][j] = a[i][j];",
                "            for (j = 0; j < SA_LAW_INPUTS; ++j) cfg->ss.b[i][j] = b[i][j];",
                "            cfg->ss.c[0][i] = c[0][i];",
                "        }",
            ]
        else:
            lines.append("        (void)i;")
        lines += [
            "        for (j = 0; j < SA_LAW_INPUTS; ++j) cfg->ss.d[0][j] = d[0][j];",
            "    }",
        ]
    lines += [
        "    return sa_config_validate(cfg);",
        "}",
        "",
        "#ifdef STRONGARM_DESIGN_DEMO",
        "#include <stdio.h>",
        "static sa_controller_t demo_ctrl; /* caller-owned, static: no heap */",
        "int main(void)",
        "{",
        "    sa_config_t cfg;",
        "    sa_input_t in = {0};",
        "    sa_output_t out;",
        "    int rc = strongarm_design_config(&cfg);",
        "    if (rc != SA_OK) { printf(\"config: %s\\n\", sa_error_message(rc)); return 1; }",
        "    rc = sa_configure(&demo_ctrl, &cfg);",
        "    if (rc != SA_OK) { printf(\"configure: %s\\n\", sa_error_message(rc)); return 1; }",
        "    /* the rest law at y = 0 is a valid starting command */",
        "    rc = sa_activate(&demo_ctrl, cfg.safe_c0);",
        "    if (rc != SA_OK) { printf(\"activate: %s\\n\", sa_error_message(rc)); return 1; }",
        "    in.t_ns = 1000000000;",
        "    in.counter = 1u;",
        "    in.valid = SA_IN_V_VALID | (cfg.f_en_sensor == SA_SENSOR_PRESENT ? SA_IN_FEN_VALID : 0u);",
        "    rc = sa_step(&demo_ctrl, &in, &out);",
        "    printf(\"strongarm design %s: step rc %d, command %.17g, u_law %.17g, mode %s, faults 0x%x\\n\",",
        "           SA_DESIGN_CONFIG_SHA256, rc, out.command, out.u_law, sa_mode_name(out.mode), (unsigned)out.faults);",
        "    return rc == SA_OK && out.faults == 0u ? 0 : 1;",
        "}",
        "#endif",
        "",
    ]
    return "\n".join(lines)


def export_c(cfg, rate_hz: float, outdir, force: bool = False, overrides: dict | None = None) -> list[Path]:
    """Write ``strongarm_design.h`` and ``strongarm_design.c`` into ``outdir``.

    Parameters
    ----------
    cfg : LoadedConfig or path
    rate_hz : float
        Controller rate (Hz).
    outdir : path
        Created if missing, with its parents.
    force : bool
        Overwrite existing files (otherwise an existing file is an error and
        nothing is written).
    overrides : dict, optional
        ``sa_config_t`` scalar fields to set (e.g. the device's real limits).

    Returns
    -------
    list of Path
        ``[header, source]``.
    """
    out = Path(outdir)
    existing = next(p for p in (out, *out.parents) if p.exists() or p == Path(p.anchor or "."))
    if existing.exists() and not existing.is_dir():
        raise ConfigError(f"{existing} is a file, not a folder", "-o")
    paths = [out / HEADER_NAME, out / SOURCE_NAME]
    if not force:
        for p in paths:
            if p.exists():
                raise ConfigError(f"{p} exists; use --force to overwrite it", "-o")
    design = design_from_config(cfg, rate_hz, overrides)
    texts = [header_text(design), source_text(design)]
    out.mkdir(parents=True, exist_ok=True)
    for p, t in zip(paths, texts):
        p.write_text(t)
    return paths
