"""The human arm in contact with the device.

Part I eq. 3 models the arm as a non-ideal force source (a Norton equivalent)::

    f_eh = u_h - S_h(y_e)

``u_h`` is the force the person would exert on a stationary device and
``S_h`` the arm's sensitivity (impedance) to the device's motion.  Three
models:

* :func:`impedance` — ``S_h`` given as a transfer function (Part I eq. 43,
  ``S_h = 0.143 s^2 + s`` lbf/rad; improper impedances are allowed here:
  the arm adds inertia to the device).
* :func:`flesh_muscle` — flesh and muscle impedances in series,
  ``1/S_h = 1/I_m1 + 1/I_m2`` with ``I_m2 = gamma s^2 + phi s (+ kappa)``
  (Part II eqs 7-9).
* :func:`servo_reflex` — the servo hypothesis of McIntyre & Bizzi used by Gadi
  et al. (eqs 3-7): a musculoskeletal second-order system whose virtual
  position is set by spinal reflexes on position and velocity delayed by
  ``d1`` and ``d2``, acting on the device through the flesh compliance ``E``.
  ``S_h`` and the intent map ``u_h = U_h theta_vd`` are derived from the
  block diagram and carry the delays in numerator and denominator.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..diagram import Diagram
from ..errors import ModelError
from ..lti import TF, as_tf

__all__ = ["Human", "impedance", "flesh_muscle", "servo_reflex", "servo_reflex_equations"]


@dataclass(frozen=True, eq=False)
class Human:
    """A human arm model.

    Attributes
    ----------
    S_h : TF
        Sensitivity ``-f_eh / y_e`` (force per unit device motion).  For a model
        given by its internal equations it is derived from them (by
        :class:`~strongarm.diagram.Diagram`) on first use.
    U_h : TF or None
        Map from the servo model's virtual desired position ``theta_vd`` (rad)
        to ``u_h`` (force on a stationary device); ``None`` when the model's
        input is the force intent ``u_h`` itself.
    delays : dict
        Values (s) of the named delays that ``S_h`` and ``U_h`` carry.
    kind : str
        ``"impedance"``, ``"flesh_muscle"`` or ``"servo_reflex"``.
    params : dict
        The parameters the model was built from.
    description : str
    equations : dict or None
        The block-level signal equations (inputs ``y_e`` and ``input_name``,
        output ``F_e``) for models with internal structure (servo-reflex), as
        used by the simulator; ``None`` when ``S_h`` is the model.
    input_name : str
        The model's input: ``"u_h"`` (force intent) or ``"theta_vd"``.
    """

    S_h_given: TF | None
    delays: dict
    kind: str
    params: dict
    description: str = ""
    equations: dict | None = None
    input_name: str = "u_h"

    def _solve(self):
        d = Diagram(inputs=["y_e", self.input_name])
        for name, terms in self.equations.items():
            d.signal(name, terms)
        sol = d.solve()
        object.__setattr__(self, "_S_h", -sol.tf("F_e", "y_e"))
        object.__setattr__(self, "_U_h", sol.tf("F_e", self.input_name))

    @property
    def S_h(self) -> TF:
        if self.S_h_given is not None:
            return self.S_h_given
        if "_S_h" not in self.__dict__:
            self._solve()
        return self.__dict__["_S_h"]

    @property
    def U_h(self) -> TF | None:
        if self.equations is None:
            return None
        if "_U_h" not in self.__dict__:
            self._solve()
        return self.__dict__["_U_h"]


def _finite(name: str, v, lo: float | None = None, strict: bool = False) -> float:
    v = float(v)
    if not np.isfinite(v):
        raise ModelError(f"must be finite, got {v}", name)
    if lo is not None and (v < lo or (strict and v == lo)):
        op = ">" if strict else ">="
        raise ModelError(f"must be {op} {lo}, got {v}", name)
    return v


def impedance(S_h, delay: float = 0.0, delay_name: str = "human.delay") -> Human:
    """``S_h`` given directly (Part I eq. 43), optionally with a pure delay (s)."""
    tf = as_tf(S_h)
    delays = {}
    if delay:
        delay = _finite(delay_name, delay, 0.0)
        tf = tf * TF([1.0], delay=delay_name)
        delays[delay_name] = delay
    return Human(S_h_given=tf, delays=delays, kind="impedance", params={}, description="human impedance S_h given as a transfer function")


def flesh_muscle(I_m1: float, gamma: float, phi: float, kappa: float = 0.0) -> Human:
    """Flesh impedance ``I_m1`` in series with muscle ``gamma s^2 + phi s + kappa``.

    Part II eqs 7-9: ``1/S_h = 1/I_m1 + 1/I_m2``; with ``I_m1 = 200`` lbf/rad,
    ``gamma = 0.36`` lbf/(rad/s^2), ``phi = 1.5`` lbf/(rad/s) and ``kappa = 0``
    (no spring term, as measured) ``S_h(0) = 0``.
    """
    I_m1 = _finite("human.I_m1", I_m1, 0.0, strict=True)
    gamma = _finite("human.gamma", gamma, 0.0)
    phi = _finite("human.phi", phi, 0.0)
    kappa = _finite("human.kappa", kappa, 0.0)
    I_m2 = TF([gamma, phi, kappa])
    if I_m2.is_zero:
        raise ModelError("the muscle impedance gamma s^2 + phi s + kappa is zero", "human")
    S_h = (TF([1.0 / I_m1]) + I_m2.inv()).inv()
    return Human(
        S_h_given=S_h,
        delays={},
        kind="flesh_muscle",
        params=dict(I_m1=I_m1, gamma=gamma, phi=phi, kappa=kappa),
        description="flesh and muscle impedances in series (Part II eqs 7-9)",
    )


_REFLEX: dict = {}


def _reflex_terms(Gp, Gv) -> tuple:
    """The terms of eq. 4, ``(1 + Gp + Gv s, -Gp e^{-s d1} - Gv s e^{-s d2})``: they depend on
    the gains only (the delays are named, their values set later), so the arms of a batch that
    differ elsewhere (K, B, the delays' values) share them (transfer functions are immutable)."""
    key = (float(Gp), float(Gv))
    terms = _REFLEX.get(key)
    if terms is None:
        if len(_REFLEX) > 256:
            _REFLEX.clear()
        terms = _REFLEX[key] = (TF([Gv, 1.0 + Gp]), TF([-Gp], delay="d1") + TF([-Gv, 0.0], delay="d2"))
    return terms


def servo_reflex_equations(J, B, K, Gp, Gv, E, la=None) -> dict:
    """Signal equations of the servo-reflex arm (Gadi et al. eqs 3-7).

    Inputs ``y_e`` (device position: m for the linear device, ``la`` given;
    rad for a rotary device on the elbow's axis, ``la = None``) and
    ``theta_vd`` (virtual desired position, rad); signals ``theta_h``,
    ``theta_v``, ``F_e`` (the force, N, or torque, N m, of the arm on the
    device) and ``tau_h`` (N m).  The reflexes carry the named delays ``d1``
    (position) and ``d2`` (velocity).
    """
    den = np.array([J, B, K])  # musculoskeletal dynamics, shared by both inputs
    # linear (eqs 5-7): F_e = E (la theta_h - y_e), tau_h = -la F_e.
    # rotary: the flesh is a torsional spring between the arm's and the device's angles,
    # tau_e = E (theta_h - y_e) and tau_h = -tau_e: eqs 5-7 with the lever la replaced by the identity.
    lever = 1.0 if la is None else la
    intent, reflex = _reflex_terms(Gp, Gv)
    return {
        "theta_h": {"tau_h": TF([1.0], den), "theta_v": TF([K], den)},
        "theta_v": {"theta_vd": intent, "theta_h": reflex},
        "F_e": {"theta_h": E * lever, "y_e": -E},
        "tau_h": {"F_e": -lever},
    }


def servo_reflex(J, B, K, Gp, Gv, E, la=None, d1=0.0, d2=0.0, geometry: str = "linear") -> Human:
    """Servo-reflex arm of McIntyre & Bizzi as used by Gadi et al. (eqs 3-7).

    Block diagram, ``geometry = "linear"`` (Gadi's ball-screw device; SI units
    N, m, rad, s)::

        theta_h = (tau_h + K theta_v) / (J s^2 + B s + K)             eq. 3
        theta_v = (1 + Gp + Gv s) theta_vd
                  - Gp e^{-s d1} theta_h - Gv s e^{-s d2} theta_h      eq. 4
        F_e     = E (la theta_h - y_e)                                eqs 5-6
        tau_h   = -la F_e                                             eq. 7

    so ``S_h = -F_e / y_e`` (N/m) and ``U_h = F_e / theta_vd`` (N/rad, with
    ``y_e = 0``).

    ``geometry = "rotary"``: a device turning about the elbow's axis, so its
    position ``y_e`` is an angle (rad) and the arm acts on it by a torque.
    Eqs 5-7 become ``tau_e = E (theta_h - y_e)`` (N m) and ``tau_h = -tau_e``,
    with ``E`` the flesh's torsional stiffness (N m/rad) and no arm length:
    ``S_h = -tau_e / y_e`` (N m/rad) and ``U_h = tau_e / theta_vd`` (N m/rad).
    This equals the linear form with ``la = 1``; a linear device at lever
    ``la`` seen at the joint (``y_e = la y_rot``, ``tau = la F_e``, ``E_rot =
    E la^2``) has ``S_h,rot = la^2 S_h,lin`` and ``U_h,rot = la U_h,lin``.

    Parameters
    ----------
    J : float
        Arm inertia, kg m^2 (printed "N m rad^-1 s^-2").
    B : float
        Arm viscous friction, N m s/rad.
    K : float
        Muscle stiffness, N m/rad.
    Gp : float
        Spinal position reflex gain, dimensionless.
    Gv : float
        Spinal velocity reflex gain, s.
    E : float
        Flesh stiffness: N/m (linear) or N m/rad (rotary).
    la : float or None
        Arm length, m: required for the linear device, refused for the rotary one.
    d1, d2 : float
        Delays of the position and velocity reflexes, s (named ``d1`` and
        ``d2`` in the characteristic quasi-polynomial).
    geometry : str
        ``"linear"`` (``y_e`` in m, forces in N) or ``"rotary"`` (``y_e`` in
        rad, torques in N m).
    """
    if geometry not in ("linear", "rotary"):
        raise ModelError(f"must be 'linear' or 'rotary', got {geometry!r}", "human.geometry")
    J = _finite("human.J", J, 0.0, strict=True)
    B = _finite("human.B", B, 0.0)
    K = _finite("human.K", K, 0.0)
    Gp = _finite("human.Gp", Gp, 0.0)
    Gv = _finite("human.Gv", Gv, 0.0)
    E = _finite("human.E", E, 0.0, strict=True)
    if geometry == "linear":
        if la is None:
            raise ModelError("the arm length is required for a linear device (geometry = \"linear\")", "human.la")
        la = _finite("human.la", la, 0.0, strict=True)
    elif la is not None:
        raise ModelError("a rotary device (geometry = \"rotary\") turns about the elbow: it has no arm length; "
                         "give E as the flesh's torsional stiffness (N m/rad)", "human.la")
    d1 = _finite("human.d1", d1, 0.0)
    d2 = _finite("human.d2", d2, 0.0)
    eqs = servo_reflex_equations(J, B, K, Gp, Gv, E, la)
    units = "y_e in m, F_e in N, E in N/m" if geometry == "linear" else "y_e in rad, F_e a torque in N m, E in N m/rad"
    return Human(
        S_h_given=None,
        delays={"d1": d1, "d2": d2},
        equations=eqs,
        input_name="theta_vd",
        kind="servo_reflex",
        params=dict(J=J, B=B, K=K, Gp=Gp, Gv=Gv, E=E, la=la, d1=d1, d2=d2, geometry=geometry),
        description=f"servo-reflex arm with delayed position/velocity reflexes (Gadi et al. eqs 3-7), "
                    f"{geometry} device ({units})",
    )
