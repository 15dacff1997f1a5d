"""The environment the extender acts on (Part I eq. 5, Section V).

``f_en = -E_n(y_e) + f_ext``.  Three kinds:

* :func:`free` — free space, ``E_n = 0`` (unconstrained manoeuvres).
* :func:`spring_damper` — ``E_n = C s + K`` (Part I eq. 42, Part II eq. 6: the
  automobile strut, ``C = 200`` lbf/(rad/s), ``K = 2050`` or ``2100`` lbf/rad).
* :func:`contact` — a one-sided spring-damper that pushes but never pulls and
  can lose contact: ``f_en = -max(0, K (y - y_c) + C y')`` for ``y > y_c``;
  linear analysis uses the in-contact law ``C s + K`` and says so.
* :func:`lifted_mass` — a mass ``m`` on a lever ``l`` lifted against gravity,
  ``E_n(y) = m l^2 y'' + m g l cos(y)`` (Part I Fig. 4b): nonlinear.  For
  linear analysis it is linearised about ``y0``:
  ``E_n ~ m l^2 s^2 - m g l sin(y0)`` with the constant ``m g l cos(y0)`` moved
  into ``f_ext``; the result says so in its notes.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .. import _poly
from ..errors import ModelError
from ..lti import TF, as_tf

__all__ = ["Environment", "free", "spring_damper", "contact", "lifted_mass", "transfer"]


@dataclass(frozen=True, eq=False)
class Environment:
    """An environment model.

    Attributes
    ----------
    E_n : TF
        The (linearised) environment impedance ``-f_en / y_e``.
    f_ext0 : float
        Constant external force at the operating point (e.g. ``-m g l cos y0``).
    kind : str
    params : dict
    notes : tuple of str
        Linearisation and other statements the reports must carry.
    """

    E_n: TF
    f_ext0: float = 0.0
    kind: str = "free"
    params: dict = field(default_factory=dict)
    notes: tuple[str, ...] = ()

    @property
    def is_free(self) -> bool:
        return self.E_n.is_zero


def _nonneg(name, v):
    v = float(v)
    if not np.isfinite(v) or v < 0:
        raise ModelError(f"must be a finite number >= 0, got {v}", name)
    return v


def free() -> Environment:
    """Free space: ``E_n = 0``."""
    return Environment(E_n=as_tf(0.0), kind="free")


def spring_damper(C: float, K: float) -> Environment:
    """Spring and damper ``E_n = C s + K`` (Part I eq. 42, Part II eq. 6)."""
    C = _nonneg("environment.C", C)
    K = _nonneg("environment.K", K)
    if C == 0 and K == 0:
        raise ModelError("C and K are both zero; use type = \"free\" for free space", "environment")
    return Environment(E_n=TF([C, K]), kind="spring_damper", params=dict(C=C, K=K))


def contact(C: float, K: float, y_c: float = 0.0) -> Environment:
    """One-sided spring-damper touched at ``y_c``; linearised in contact for analysis."""
    C = _nonneg("environment.C", C)
    K = _nonneg("environment.K", K)
    if K == 0 and C == 0:
        raise ModelError("C and K are both zero", "environment")
    y_c = float(y_c)
    if not np.isfinite(y_c):
        raise ModelError(f"must be finite, got {y_c}", "environment.y_c")
    note = (
        "one-sided contact: linear analysis assumes permanent contact (E_n = C s + K); "
        "the simulation applies f_en = -max(0, K (y - y_c) + C y') and can lose contact"
    )
    return Environment(E_n=TF([C, K]), kind="contact", params=dict(C=C, K=K, y_c=y_c), notes=(note,))


def lifted_mass(m: float, l: float, g: float = 9.81, y0: float = 0.0) -> Environment:
    """A mass ``m`` at lever ``l`` under gravity ``g``, linearised about ``y0`` (rad).

    Part I Fig. 4b: ``E_n(y) = m l^2 y'' + m g l cos(y)``.  Linearisation:
    ``E_n ~ m l^2 s^2 - m g l sin(y0)``, ``f_ext0 = -m g l cos(y0)``.
    """
    m = float(m)
    if not np.isfinite(m) or m <= 0:
        raise ModelError(f"must be a finite number > 0, got {m}", "environment.m")
    l = _nonneg("environment.l", l)
    if l == 0:
        raise ModelError("must be > 0", "environment.l")
    g = _nonneg("environment.g", g)
    y0 = float(y0)
    if not np.isfinite(y0):
        raise ModelError(f"must be finite, got {y0}", "environment.y0")
    k_lin = -m * g * l * np.sin(y0)
    E_n = [m * l * l, 0.0, k_lin]
    note = (
        f"lifted mass linearised about y0 = {y0 + 0.0:g} rad: E_n = {_poly.to_str(E_n, fmt='g')}; "
        f"constant load m g l cos(y0) = {m * g * l * np.cos(y0):g} enters as f_ext"
    )
    return Environment(
        E_n=TF(E_n),
        f_ext0=-m * g * l * np.cos(y0),
        kind="lifted_mass",
        params=dict(m=m, l=l, g=g, y0=y0),
        notes=(note,),
    )


def transfer(E_n) -> Environment:
    """``E_n`` given as a transfer function (may be improper: an impedance)."""
    return Environment(E_n=as_tf(E_n), kind="transfer")
