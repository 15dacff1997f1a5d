"""The force augmenting device of Gadi et al. (IMECE 2013), as a coupled system.

A block of mass ``M`` on a ball screw driven by a motor (eq. 2)::

    M y'' + K_f y' = F = F_A + F_e - W,        W = M g              (eq. 1)
    F_A = (K_A - 1) F_e - K_d y' - K_p y                            (eq. 8)

The person is the servo-reflex arm of eqs 3-7
(:func:`strongarm.models.human.servo_reflex`).  In the framework of Part I
this is an extender whose primary loop is the PD part of eq. 8
(``G_e = S_eh = S_en = 1/(M s^2 + (K_f + K_d) s + K_p)``,
:func:`strongarm.models.extender.primary_pd`), a compensator ``H1 = K_A - 1``
on the human force, no environment impedance, and gravity ``-W`` as a constant
external force on the block.  The characteristic function of the
interconnection then equals Gadi eq. 9 (eqs 10-14) up to a constant factor,
which a test checks.
"""

from __future__ import annotations

from ..system import CoupledSystem
from . import compensators as C
from . import environment as En
from . import extender as X
from . import human as Hm

__all__ = ["build"]

_MEMO: dict = {}


def _memo(key, make):
    """Reuse blocks across the rebuilds of a parameter sweep (blocks are immutable)."""
    if key not in _MEMO:
        if len(_MEMO) > 256:
            _MEMO.clear()
        _MEMO[key] = make()
    return _MEMO[key]


def build(human: dict, device: dict, controller: dict, name: str = "", excitation: str = "f_ext",
          blame=None) -> CoupledSystem:
    """Couple the device, the PD + augmenting controller and the servo-reflex arm.

    Parameters
    ----------
    human : dict
        ``J, B, K, Gp, Gv, E, la, d1, d2`` (see :func:`~strongarm.models.human.servo_reflex`).
    device : dict
        ``M`` (kg), ``Kf`` (N s/m), ``g`` (m/s^2, for the load ``W = M g``).
    controller : dict
        ``KA`` (dimensionless), ``Kd`` (kg/s), ``Kp`` (kg/s^2).
    excitation : str
        ``"f_ext"`` (default): amplification is the share of the load the
        person holds; ``"u_h"``: the person's intent drives it.
    blame : callable, optional
        See :class:`~strongarm.system.CoupledSystem`.
    """
    ext = _memo(("pd", device["M"], device.get("Kf", 0.0), controller["Kd"], controller["Kp"]),
                lambda: X.primary_pd(device["M"], device.get("Kf", 0.0), controller["Kd"], controller["Kp"]))
    hum = _memo(("human",) + tuple(sorted(human.items())), lambda: Hm.servo_reflex(**human))
    comp = C.augmenting(controller["KA"])
    W = float(device["M"]) * float(device.get("g", 9.81))
    notes = (
        f"gravity W = M g = {W:g} N acts as a constant external force f_ext = -W; it does not "
        "affect stability (Gadi et al., before eq. 9)",
    )
    return CoupledSystem(
        ext, hum, En.free(), comp, name=name, notes=notes, load=-W, excitation=excitation, blame=blame
    )
