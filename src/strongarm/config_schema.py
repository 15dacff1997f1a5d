"""The config schema: one pydantic model per TOML table, each key with its type, unit, default,
domain and the seed equation it enters.

This module is the one source of the config reference: ``docs/config.md`` is generated from
these classes (:func:`strongarm.config_doc.config_markdown`): the class docstring describes the
table, each field's ``description`` the key, and its ``json_schema_extra`` the unit (``unit``)
and the seed equation (``eq``).  Loading, overrides and building are in :mod:`strongarm.config`.

Seeds: "Part I" is Kazerooni 1990 (SMC), "Part II" its experimental companion, "Gadi" is Gadi
et al. 2013 (IMECE).
"""

from __future__ import annotations

from typing import Annotated, Any, Literal, Union

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = [
    "Config", "TFSpec", "TFEntry", "TFValue", "Finite", "Pos", "NonNeg", "F",
    "FittedActuator", "PhysicalActuator", "VelocityLoopGains", "PositionLoopGains",
    "VelocityExtender", "PositionExtender", "TransferExtender",
    "ImpedanceHuman", "FleshMuscleHuman", "ServoReflexHuman",
    "FreeEnv", "SpringDamperEnv", "ContactEnv", "LiftedMassEnv", "TransferEnv",
    "Realization", "FirstOrderComp", "ForceShapingComp", "ImpedanceShapingComp", "TransferComp",
    "DeviceCfg", "ControllerCfg", "LimitsCfg", "SimulationCfg", "QPTerm", "QuasiPolynomialCfg",
    "AnalysisCfg",
]

Finite = Annotated[float, Field(allow_inf_nan=False)]
Pos = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNeg = Annotated[float, Field(ge=0, allow_inf_nan=False)]


def F(default: Any = ..., doc: str = "", unit: str = "", eq: str = ""):
    """A field with its description, unit and seed equation (read by the reference generator)."""
    extra = {k: v for k, v in (("unit", unit), ("eq", eq)) if v}
    return Field(default, description=doc, json_schema_extra=extra or None)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", strict=True, frozen=True)


# ----------------------------------------------------------------- TF specs
class TFSpec(_Strict):
    """A transfer function: ``num``/``den`` (highest power of ``s`` first) or ``zeros``/``poles``/``gain``.

    Wherever a transfer function is expected, a plain number is a constant gain and an ``n x n``
    list of lists of entries is a matrix (MIMO).  Complex zeros and poles are written ``[re, im]``
    and must come in conjugate pairs.  Each coefficient is a parameter: ``--set
    human.S_h.num[2]=80``, ``--spread extender.G_e.den[1]=10%``, ``--gain compensator.H1.num[0]``
    (0-based, highest power first; a matrix entry is ``extender.G_e[0][1].num[0]``).
    """

    num: list[Finite] | None = F(None, "numerator coefficients, highest power of s first")
    den: list[Finite] | None = F(None, "denominator coefficients, highest power of s first (default [1])")
    zeros: list[Finite | list[Finite]] | None = F(None, "zeros; a complex pair as [re, im] and [re, -im]", "rad/s")
    poles: list[Finite | list[Finite]] | None = F(None, "poles; a complex pair as [re, im] and [re, -im]", "rad/s")
    gain: Finite | None = F(None, "the factor k of k prod(s - z) / prod(s - p) (not the DC gain)")
    delay: NonNeg = F(0.0, "a pure delay: the transfer function is multiplied by exp(-s delay)", "s")

    @model_validator(mode="after")
    def _one_form(self):
        rational = self.num is not None or self.den is not None
        zpk = self.zeros is not None or self.poles is not None or self.gain is not None
        if rational and zpk:
            raise ValueError("give either num/den or zeros/poles/gain, not both")
        if not rational and not zpk:
            raise ValueError("give num (and den) or zeros/poles/gain")
        if rational and self.num is None:
            raise ValueError("num is missing")
        if rational and self.num is not None and len(self.num) == 0:
            raise ValueError("num must not be empty")
        if self.den is not None and (len(self.den) == 0 or not any(self.den)):
            raise ValueError("den must have a non-zero coefficient")
        if zpk and self.gain is None:
            raise ValueError("gain is missing")
        return self


TFEntry = Union[TFSpec, Finite]
TFValue = Union[TFEntry, list[list[TFEntry]]]


# ----------------------------------------------------------------- extender
class FittedActuator(_Strict):
    """Servovalve and rotary hydraulic actuator with the fitted ``K_q/D_m, omega_e, zeta_e``
    (Part II App. A, Part I App. A eqs 48-53): ``v_e = G_p i + G_d (l_eh f_eh + l_en f_en)``."""

    form: Literal["fitted"] = F("fitted", "how the actuator is given")
    Kq_over_Dm: Pos = F(doc="flow gain over displacement K_q/D_m", unit="(rad/s)/A", eq="Part II eq. A5")
    omega_e: Pos = F(doc="hydraulic natural frequency", unit="rad/s", eq="Part II eq. A5")
    zeta_e: Pos = F(doc="hydraulic damping ratio", unit="1", eq="Part II eq. A5")
    Kp_over_Dm2: Pos = F(doc="pressure gain over displacement squared K_p/D_m^2", unit="(rad/s)/(lbf in)",
                         eq="Part II eq. A6")
    D_m: Pos = F(doc="motor displacement (for the zero of G_d)", unit="in^3/rad", eq="Part II eq. A6")
    V_t: Pos = F(doc="total oil volume (for the zero of G_d)", unit="in^3", eq="Part II eq. A6")
    beta_e: Pos = F(doc="oil bulk modulus (for the zero of G_d)", unit="psi", eq="Part II eq. A6")
    l_eh: Pos = F(doc="moment arm of the human force f_eh", unit="in", eq="Part II eq. A4")
    l_en: Pos = F(doc="moment arm of the environment force f_en", unit="in", eq="Part II eq. A4")


class PhysicalActuator(_Strict):
    """The same actuator from its physical constants (Part II App. A eqs A1-A3):
    ``omega_e = D_m sqrt(4 beta_e/(V_t J))``, ``zeta_e = (K_p/D_m) sqrt(beta_e J/V_t)``."""

    form: Literal["physical"] = F(doc="how the actuator is given")
    K_q: Pos = F(doc="servovalve flow gain", unit="(in^3/s)/A", eq="Part II eq. A1")
    K_p: Pos = F(doc="servovalve pressure gain", unit="in^5/(s lbf)", eq="Part II eq. A1")
    D_m: Pos = F(doc="motor displacement", unit="in^3/rad", eq="Part II eq. A2")
    J: Pos = F(doc="inertia of the moving parts", unit="in lbf s^2", eq="Part II eq. A2")
    beta_e: Pos = F(doc="oil bulk modulus", unit="psi", eq="Part II eq. A3")
    V_t: Pos = F(doc="total oil volume", unit="in^3", eq="Part II eq. A3")
    l_eh: Pos = F(doc="moment arm of the human force f_eh", unit="in", eq="Part II eq. A4")
    l_en: Pos = F(doc="moment arm of the environment force f_en", unit="in", eq="Part II eq. A4")


Actuator = Annotated[Union[FittedActuator, PhysicalActuator], Field(discriminator="form")]


class VelocityLoopGains(_Strict):
    """The PD velocity loop of Part II Fig. 3: ``e = u_e - K_ad K_t v_e``, ``i = K_b K_da (K1 + K2 s) e``."""

    K_t: Pos = F(doc="tachometer gain", unit="V/(rad/s)", eq="Part II Fig. 3")
    K_b: Pos = F(doc="servo controller board gain", unit="A/V", eq="Part II Fig. 3")
    K_da: Pos = F(doc="D/A converter gain", unit="V/number", eq="Part II Fig. 3")
    K_ad: Pos = F(doc="A/D converter gain", unit="number/V", eq="Part II Fig. 3")
    K1: Finite = F(doc="PD proportional gain", unit="1", eq="Part II Fig. 3")
    K2: Finite = F(doc="PD derivative gain", unit="s", eq="Part II Fig. 3")


class PositionLoopGains(_Strict):
    """The position loop of Part I Fig. 9: ``e = K_o u_e - K_IO y_e``, ``i = K_b K_da (K1 e - K2 K_ad K_t v_e)``."""

    K_t: Pos = F(doc="tachometer gain", unit="V/(rad/s)", eq="Part I Fig. 9")
    K_b: Pos = F(doc="servo controller board gain", unit="A/V", eq="Part I Fig. 9")
    K_da: Pos = F(doc="D/A converter gain", unit="V/number", eq="Part I Fig. 9")
    K_ad: Pos = F(doc="A/D converter gain", unit="number/V", eq="Part I Fig. 9")
    K_IO: Pos = F(doc="encoder gain through the parallel I/O", unit="number/rad", eq="Part I Fig. 9")
    K_o: Pos = F(doc="precompensator gain on the command", unit="number/rad", eq="Part I Fig. 9")
    K1: Finite = F(doc="position gain", unit="1", eq="Part I Fig. 9")
    K2: Finite = F(doc="velocity feedback gain", unit="1", eq="Part I Fig. 9")


class VelocityExtender(_Strict):
    """Velocity-controlled hydraulic extender with its PD velocity loop (Part II Fig. 3, eqs 3-5);
    ``G_e``, ``S_eh``, ``S_en`` are derived from the block diagram (one position integrator)."""

    type: Literal["velocity_pd"] = F(doc="extender model")
    actuator: Actuator = F(doc="the servovalve and actuator ([extender.actuator])")
    loop: VelocityLoopGains = F(doc="the loop's gains ([extender.loop])")


class PositionExtender(_Strict):
    """Position-controlled hydraulic extender (Part I Fig. 9, eqs 39-41)."""

    type: Literal["position_pd"] = F(doc="extender model")
    actuator: Actuator = F(doc="the servovalve and actuator ([extender.actuator])")
    loop: PositionLoopGains = F(doc="the loop's gains ([extender.loop])")


class TransferExtender(_Strict):
    """The extender given by its three transfer functions, ``y_e = G_e u_e + S_eh f_eh + S_en f_en``
    (Part I eqs 1 and 29), with its primary (stabilising) loop already closed.

    All three map to the device's **position** ``y_e`` (m or rad, in your units).  For a device
    whose command sets a velocity (a velocity-controlled motor drive) with response
    ``G_v = v_e/u_e``, give ``G_e = G_v / s``: append a ``0.0`` to ``den`` (the position
    integrator; Part II eq. 3 has it).  ``S_eh`` and ``S_en`` are the device's compliances:
    the position per unit force of the person (``S_eh``) and of the environment (``S_en``) with
    the command held at zero and the primary loop running.  Derive them from the device model
    (e.g. a motor of inertia ``J`` and damping ``B`` behind a velocity loop ``C(s)`` with the
    force at lever ``l``: ``S_eh = l / (s (J s + B + C(s)))``), or measure them: hold ``u_e = 0``,
    push with a known force and record the position (a frequency response), then fit.
    """

    type: Literal["transfer"] = F(doc="extender model")
    G_e: TFValue = F(doc="y_e/u_e: position per unit command (a velocity response G_v goes in as G_v/s)",
                     unit="position/command", eq="Part I eq. 29")
    S_eh: TFValue = F(doc="y_e/f_eh: position per unit human force (compliance at the person)",
                      unit="position/force", eq="Part I eq. 29")
    S_en: TFValue = F(doc="y_e/f_en: position per unit environment force (compliance at the load)",
                      unit="position/force", eq="Part I eq. 29")


ExtenderCfg = Annotated[Union[VelocityExtender, PositionExtender, TransferExtender], Field(discriminator="type")]


# -------------------------------------------------------------------- human
class ImpedanceHuman(_Strict):
    """The arm as a non-ideal force source ``f_eh = u_h - S_h y_e`` with ``S_h`` given (Part I
    eqs 3 and 43; improper impedances such as ``0.143 s^2 + s`` are allowed: the arm adds inertia).
    A stiffness inside ``S_h`` is its last (constant) coefficient, a parameter like any other:
    ``human.S_h.num[2]`` for ``num = [m, c, k]``."""

    type: Literal["impedance"] = F(doc="arm model")
    S_h: TFValue = F(doc="-f_eh/y_e: force per unit device position (the arm's impedance)",
                     unit="force/position", eq="Part I eq. 43")


class FleshMuscleHuman(_Strict):
    """Flesh and muscle impedances in series: ``1/S_h = 1/I_m1 + 1/(gamma s^2 + phi s + kappa)``
    (Part II eqs 7-9)."""

    type: Literal["flesh_muscle"] = F(doc="arm model")
    I_m1: Pos = F(doc="flesh stiffness", unit="lbf/rad", eq="Part II eq. 7")
    gamma: NonNeg = F(doc="muscle inertia", unit="lbf/(rad/s^2)", eq="Part II eq. 8")
    phi: NonNeg = F(doc="muscle damping", unit="lbf/(rad/s)", eq="Part II eq. 8")
    kappa: NonNeg = F(0.0, "muscle stiffness (Part II measures none)", "lbf/rad", "Part II eq. 8")


class ServoReflexHuman(_Strict):
    """The servo-reflex arm of McIntyre & Bizzi (Gadi eqs 3-7): a second-order musculoskeletal
    system whose virtual position is set by spinal reflexes on position (delay ``d1``) and velocity
    (delay ``d2``), acting on the device through the flesh stiffness ``E``.

    ``geometry = "linear"`` (Gadi's device): ``y_e`` in m, ``F_e = E (la theta_h - y_e)`` in N,
    ``E`` in N/m, arm length ``la`` in m.  ``geometry = "rotary"``: a device turning about the
    elbow's axis, ``y_e`` in rad, the torque ``E (theta_h - y_e)`` in N m, ``E`` the flesh's
    torsional stiffness in N m/rad and no ``la`` (the linear form with ``la = 1``; a linear ``E``
    at lever ``la`` is ``E la^2`` at the joint)."""

    type: Literal["servo_reflex"] = F(doc="arm model")
    geometry: Literal["linear", "rotary"] = F("linear", "the device moves along a line (m) or about the elbow (rad)")
    J: Pos = F(doc="arm inertia", unit="kg m^2", eq="Gadi eq. 3")
    B: NonNeg = F(doc="arm viscous friction", unit="N m s/rad", eq="Gadi eq. 3")
    K: NonNeg = F(doc="muscle stiffness", unit="N m/rad", eq="Gadi eq. 3")
    Gp: NonNeg = F(doc="spinal position reflex gain", unit="1", eq="Gadi eq. 4")
    Gv: NonNeg = F(doc="spinal velocity reflex gain", unit="s", eq="Gadi eq. 4")
    E: Pos = F(doc="flesh stiffness", unit="N/m (linear), N m/rad (rotary)", eq="Gadi eq. 5")
    la: Pos | None = F(None, "arm length: required for linear, refused for rotary", "m", "Gadi eqs 6-7")
    d1: NonNeg = F(0.0, "delay of the position reflex", "s", "Gadi eq. 4")
    d2: NonNeg = F(0.0, "delay of the velocity reflex", "s", "Gadi eq. 4")

    @model_validator(mode="after")
    def _lever(self):
        if self.geometry == "linear" and self.la is None:
            raise ValueError("la (arm length, m) is required for a linear device; for a device turning about "
                             "the elbow give geometry = \"rotary\" (E in N m/rad, no la)")
        if self.geometry == "rotary" and self.la is not None:
            raise ValueError("a rotary device (geometry = \"rotary\") has no arm length la: give E as the "
                             "flesh's torsional stiffness (N m/rad)")
        return self


HumanCfg = Annotated[Union[ImpedanceHuman, FleshMuscleHuman, ServoReflexHuman], Field(discriminator="type")]


# -------------------------------------------------------------- environment
class FreeEnv(_Strict):
    """Free space: ``E_n = 0`` (unconstrained manoeuvres, Part II ineq. 12)."""

    type: Literal["free"] = F(doc="environment model")


class SpringDamperEnv(_Strict):
    """``f_en = f_ext - (C s + K) y_e`` (Part I eq. 42, Part II eq. 6: the automobile strut)."""

    type: Literal["spring_damper"] = F(doc="environment model")
    C: NonNeg = F(doc="damping", unit="force/(position/s)", eq="Part I eq. 42")
    K: NonNeg = F(doc="stiffness", unit="force/position", eq="Part I eq. 42")


class ContactEnv(_Strict):
    """A one-sided spring-damper touched at ``y_c``: ``f_en = -max(0, K (y - y_c) + C y')`` for
    ``y > y_c`` (pushes, never pulls); linear analysis uses the in-contact law ``C s + K``."""

    type: Literal["contact"] = F(doc="environment model")
    C: NonNeg = F(doc="damping in contact", unit="force/(position/s)", eq="Part I eq. 42")
    K: NonNeg = F(doc="stiffness in contact", unit="force/position", eq="Part I eq. 42")
    y_c: Finite = F(0.0, "position where contact begins", "position")


class LiftedMassEnv(_Strict):
    """A mass ``m`` on a lever ``l`` lifted against gravity: ``E_n(y) = m l^2 y'' + m g l cos(y)``
    (Part I Fig. 4b); linearised about ``y0`` for linear analysis (``m l^2 s^2 - m g l sin y0``,
    the constant moved into ``f_ext``), simulated nonlinear."""

    type: Literal["lifted_mass"] = F(doc="environment model")
    m: Pos = F(doc="mass", unit="kg (or the config's mass unit)", eq="Part I Fig. 4b")
    l: Pos = F(doc="lever length", unit="m", eq="Part I Fig. 4b")
    g: NonNeg = F(9.81, "gravity", "m/s^2", "Part I Fig. 4b")
    y0: Finite = F(0.0, "operating angle of the linearisation", "rad")


class TransferEnv(_Strict):
    """``f_en = f_ext - E_n y_e`` with ``E_n`` given (Part I eq. 5)."""

    type: Literal["transfer"] = F(doc="environment model")
    E_n: TFValue = F(doc="-f_en/y_e: the environment's impedance", unit="force/position", eq="Part I eq. 5")


EnvCfg = Annotated[
    Union[FreeEnv, SpringDamperEnv, ContactEnv, LiftedMassEnv, TransferEnv], Field(discriminator="type")
]


# -------------------------------------------------------------- compensator
class Realization(_Strict):
    """Realisation poles ``(p/(s+p))^n`` that make an inverted-plant design proper (Part I eqs 46-47
    add "two high-frequency poles" without saying where: here they are a visible parameter)."""

    n: Annotated[int, Field(ge=0, le=8)] | None = F(None, "number of poles (default: the fewest that make H1, H2 proper)")
    frequency_rad_s: Pos | None = F(None, "their frequency p (default: chosen from the plant, reported)", "rad/s")


class FirstOrderComp(_Strict):
    """``H1 = K_h K_r K_ad / (tau s + 1)``, ``H2 = 0`` (Part II eq. 10)."""

    type: Literal["first_order"] = F(doc="compensator model")
    Kh: NonNeg = F(doc="design gain", unit="1", eq="Part II eq. 10")
    Kr: Pos = F(doc="force sensor gain", unit="V/lbf", eq="Part II eq. 10")
    Kad: Pos = F(doc="A/D converter gain", unit="number/V", eq="Part II eq. 10")
    tau: NonNeg = F(doc="filter time constant (0: no filter)", unit="s", eq="Part II eq. 10")


class ForceShapingComp(_Strict):
    """Force reflection by ``alpha``: ``H1 = 2/(alpha E_n G_e M)``, ``H2 = 1/(E_n G_e)`` (Part I
    eqs 15-16, 44-47); needs a non-zero ``E_n`` and one degree of freedom."""

    type: Literal["force_shaping"] = F(doc="compensator model")
    alpha: Pos = F(doc="force reduction: the person feels alpha times the load force", unit="1",
                   eq="Part I eq. 44")
    M_cutoff_rad_s: Pos | None = F(None, "bandwidth of the shaping filter M (default: none)", "rad/s", "Part I eq. 45")
    realization: Realization = F(Realization(), "realisation poles ([compensator.realization])")


class ImpedanceShapingComp(_Strict):
    """Apparent masses ``D = diag(m_i s^2)`` the person feels (Part I eqs 17-21)."""

    type: Literal["impedance_shaping"] = F(doc="compensator model")
    masses: list[Pos] = F(doc="apparent mass of each degree of freedom", unit="force/(position/s^2)",
                          eq="Part I eq. 17")
    realization: Realization = F(Realization(), "realisation poles ([compensator.realization])")


class TransferComp(_Strict):
    """``u_e = H1 f_eh + H2 f_en`` with both given (Part I Fig. 7)."""

    type: Literal["transfer"] = F(doc="compensator model")
    H1: TFValue = F(doc="command per unit human force", unit="command/force", eq="Part I Fig. 7")
    H2: TFValue = F(0.0, "command per unit environment force", "command/force", "Part I Fig. 7")


CompCfg = Annotated[
    Union[FirstOrderComp, ForceShapingComp, ImpedanceShapingComp, TransferComp], Field(discriminator="type")
]


# -------------------------------------------------------------------- FAD
class DeviceCfg(_Strict):
    """The moving block of the force augmenting device: ``M y'' + K_f y' = F_A + F_e - M g`` (Gadi eq. 2)."""

    M: Pos = F(doc="mass of the moving block", unit="kg", eq="Gadi eq. 2")
    Kf: NonNeg = F(0.0, "viscous friction", "N s/m", "Gadi eq. 2")
    g: NonNeg = F(9.81, "gravity (not stated by Gadi)", "m/s^2", "Gadi eq. 2")


class ControllerCfg(_Strict):
    """The augmenting control law ``F_A = (K_A - 1) F_e - K_d y' - K_p y`` (Gadi eq. 8)."""

    KA: NonNeg = F(doc="force augmenting factor", unit="1", eq="Gadi eq. 8")
    Kd: NonNeg = F(doc="damping gain", unit="kg/s", eq="Gadi eq. 8")
    Kp: NonNeg = F(doc="position gain", unit="kg/s^2", eq="Gadi eq. 8")


class LimitsCfg(_Strict):
    """Limits on the controller's command (``u_e``, or ``F_A`` of a force augmenting device) in simulation."""

    command_min: Finite | None = F(None, "lowest command (default: none)", "command")
    command_max: Finite | None = F(None, "highest command (default: none)", "command")
    rate_max: Pos | None = F(None, "largest rate of change of the command (default: none)", "command/s")

    @model_validator(mode="after")
    def _order(self):
        if self.command_min is not None and self.command_max is not None and self.command_min >= self.command_max:
            raise ValueError("command_min must be below command_max")
        return self


class SimulationCfg(_Strict):
    """``[simulation]``: the default run of ``strongarm simulate`` (options override each key)."""

    duration: Pos = F(10.0, "length of the run", "s")
    dt: Pos = F(0.001, "integration step", "s")
    method: Literal["rk4", "adaptive"] = F("rk4", "integrator (adaptive: delay-free models only)")
    Ts: Pos | None = F(None, "controller sample time (default: continuous control)", "s")
    discretization: Literal["zoh", "tustin"] = F("zoh", "how a sampled controller is discretised")
    prewarp_rad_s: Pos | None = F(None, "Tustin prewarp frequency", "rad/s")
    computation_delay: bool = F(False, "a sampled controller's command applies one sample late")
    input: dict[str, Any] | None = F(None, "the person's input (u_h, or theta_vd of a servo-reflex arm): "
                                           "{kind = \"pulses\", amp = 3, ...}; kinds: zero, constant, step, ramp, "
                                           "smooth, sine, chirp, pulses, csv")
    load: dict[str, Any] | None = F(None, "an external force f_ext added to the model's load (same form as input)")
    limits: LimitsCfg = F(LimitsCfg(), "command limits ([simulation.limits])")
    initial: Literal["equilibrium", "rest"] = F("equilibrium", "start at the static equilibrium under the load, "
                                                               "or at rest at zero")


class QPTerm(_Strict):
    """One term ``p(s) exp(-s sum_k n_k d_k)`` of a quasi-polynomial."""

    coeffs: list[Finite] = F(doc="coefficients of p(s), highest power first")
    multiples: dict[str, Annotated[int, Field(ge=0)]] = F({}, "the multiple n_k of each named delay d_k (default: none)")


class QuasiPolynomialCfg(_Strict):
    """A characteristic quasi-polynomial given directly, for systems strongarm has no model for;
    only the stability and delay analyses apply (``analyze``, ``delays``)."""

    delays: dict[str, NonNeg] = F(doc="the value of each named delay, e.g. {d1 = 0.1}", unit="s")
    terms: list[QPTerm] = F(doc="the terms, [{coeffs = [...], multiples = {d1 = 1}}, ...]")

    @model_validator(mode="after")
    def _names(self):
        if not self.terms:
            raise ValueError("terms must not be empty")
        for i, t in enumerate(self.terms):
            unknown = set(t.multiples) - set(self.delays)
            if unknown:
                raise ValueError(f"terms[{i}] uses delays {sorted(unknown)} that are not in delays")
            if not t.coeffs or not any(t.coeffs):
                raise ValueError(f"terms[{i}] has no non-zero coefficient")
        return self


class AnalysisCfg(_Strict):
    """``[analysis]``: defaults of ``strongarm analyze``."""

    gain: str | None = F(None, "the parameter whose stable and small-gain intervals are computed "
                               "(a config path, e.g. \"compensator.Kh\"; default --gain)")
    excitation: Literal["u_h", "f_ext"] | None = F(None, "the input of the amplification ratio: the person "
                                                         "(u_h, default for extenders) or a load (f_ext, default "
                                                         "for a force augmenting device)")


class Config(_Strict):
    """A strongarm config: the top-level keys and tables."""

    title: str = F("", "a title for reports and figures")
    description: str = F("", "free text")
    units: str = F("", "the units used, force first (\"lbf, in, rad, s\"); reports label forces with the first")
    model: Literal["extender", "fad", "quasipolynomial"] = F(
        doc="the model family: an extender with compensators (Part I/II), a force augmenting device (Gadi), "
            "or a quasi-polynomial")
    extender: ExtenderCfg | None = F(None, "[extender] (model = \"extender\")")
    human: HumanCfg | None = F(None, "[human] (extender and fad)")
    quasipolynomial: QuasiPolynomialCfg | None = F(None, "[quasipolynomial] (model = \"quasipolynomial\")")
    environment: EnvCfg | None = F(None, "[environment] (model = \"extender\")")
    compensator: CompCfg | None = F(None, "[compensator] (model = \"extender\")")
    device: DeviceCfg | None = F(None, "[device] (model = \"fad\")")
    controller: ControllerCfg | None = F(None, "[controller] (model = \"fad\")")
    analysis: AnalysisCfg = F(AnalysisCfg(), "[analysis]")
    simulation: SimulationCfg = F(SimulationCfg(), "[simulation]")
    runtime: dict[str, Finite] = F({}, "fields of the C runtime's sa_config_t describing the device (its real "
                                       "limits, sensor ranges, release force...), checked by export-c; see "
                                       "runtime/include")
    variants: dict[str, dict[str, Any]] = F({}, "[variants.NAME]: tables merged over the base (a sub-table whose "
                                                "type differs replaces it); select with --variant NAME")

    @model_validator(mode="after")
    def _family(self):
        if self.model == "quasipolynomial":
            if self.quasipolynomial is None:
                raise ValueError('[quasipolynomial] is required for model = "quasipolynomial"')
            for k in ("extender", "human", "environment", "compensator", "device", "controller"):
                if getattr(self, k) is not None:
                    raise ValueError(f'[{k}] does not belong to model = "quasipolynomial"')
            return self
        if self.quasipolynomial is not None:
            raise ValueError('[quasipolynomial] needs model = "quasipolynomial"')
        if self.human is None:
            raise ValueError("[human] is required")
        if self.model == "extender":
            for k in ("extender", "environment", "compensator"):
                if getattr(self, k) is None:
                    raise ValueError(f"[{k}] is required for model = \"extender\"")
            for k in ("device", "controller"):
                if getattr(self, k) is not None:
                    raise ValueError(f"[{k}] belongs to model = \"fad\", not \"extender\"")
        else:
            for k in ("device", "controller"):
                if getattr(self, k) is None:
                    raise ValueError(f"[{k}] is required for model = \"fad\"")
            for k in ("extender", "compensator"):
                if getattr(self, k) is not None:
                    raise ValueError(f"[{k}] belongs to model = \"extender\", not \"fad\"")
            if self.human.type != "servo_reflex":
                raise ValueError("model = \"fad\" needs human.type = \"servo_reflex\"")
            if self.human.geometry != "linear":
                raise ValueError("model = \"fad\" is Gadi's linear device (M in kg, y in m): it needs "
                                 "human.geometry = \"linear\"; model a rotary device as model = \"extender\"")
        return self
