"""The coupled human-extender-environment system (Part I eqs 29-31, Fig. 7).

Blocks::

    y_e  = G_e u_e + S_eh f_eh + S_en f_en      extender            (eq. 29)
    f_en = f_ext - E_n y_e                     environment         (eq. 30)
    f_eh = u_h - S_h y_e                       human               (eq. 31)
    u_e  = H1 f_eh + H2 f_en                   compensators        (Fig. 7)

are interconnected by :class:`strongarm.diagram.Diagram`; every closed-loop
map between the inputs ``u_h, f_ext`` and the signals ``y_e, f_eh, f_en,
u_e`` and the characteristic (quasi-)polynomial ``Delta`` come from that
interconnection.  The force augmenting device of Gadi et al. is the same
structure with ``H1 = K_A - 1`` and the PD terms in the primary loop
(:mod:`strongarm.models.fad`); its ``Delta`` equals Gadi eq. 9 up to a
constant factor.

Cancellations are explicit.  A velocity-controlled extender has a position
integrator; with an arm for which ``S_h(0) = 0`` and free space, no force
feeds the position back, ``Delta`` has an exact factor ``s`` and every force
map's numerator has it too.  :attr:`CoupledSystem.hidden_integrators` counts
those exact factors; :attr:`CoupledSystem.force_characteristic` is ``Delta``
with them removed, and :meth:`CoupledSystem.cancellation_notes` says so in
words.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Mapping

import numpy as np

from . import _poly
from .delay import QPoly
from .diagram import Diagram, SolvedDiagram
from .errors import ModelError, NotApplicableError
from .lti import TF, TFMatrix, as_tf
from .models.compensators import Compensators
from .models.environment import Environment
from .models.extender import Extender
from .models.human import Human

__all__ = ["CoupledSystem", "QuasiPolynomialSystem", "SIGNALS", "INPUTS", "s_factor", "check_representable",
           "COEFFICIENT_LIMIT"]

SIGNALS = ("y_e", "f_eh", "f_en", "u_e")
INPUTS = ("u_h", "f_ext")


def s_factor(q: QPoly) -> int:
    """Largest ``k`` such that ``s^k`` divides every term of ``q`` exactly."""
    if q.is_zero:
        return 10**9
    return min(_poly.trailing_zeros(c) for c in q.terms.values())


def divide_s(q: QPoly, k: int) -> QPoly:
    """``q / s^k`` (exact: every term must have ``k`` zero trailing coefficients)."""
    if k == 0:
        return q
    return QPoly._raw(q.names, {e: c[: len(c) - k] for e, c in q.terms.items()})


def cancel_s(t: TF) -> TF:
    """``t`` with the factor ``s^k`` common to its numerator and denominator removed exactly
    (the position integrator of a velocity-controlled extender that no force map sees)."""
    if t.num.is_zero:
        return t
    k = min(s_factor(t.num), s_factor(t.den))
    return TF._raw(divide_s(t.num, k), divide_s(t.den, k)) if k else t


#: The largest characteristic-function coefficient analysed.  Double precision overflows at
#: 1.8e308; evaluating ``Delta(s)``, scaling it for its roots or forming its derivative multiplies
#: the coefficients by powers of ``|s|`` and by the degree, which needs this headroom.
COEFFICIENT_LIMIT = 1e250


def check_representable(q: QPoly, blame=None) -> QPoly:
    """``q``, or a :class:`ModelError` when a coefficient is not finite or beyond
    :data:`COEFFICIENT_LIMIT` (a parameter such as ``Kh = 1e300`` overflows the products that
    make ``Delta``); the error names ``blame()``'s ``(path, value)`` when given."""
    with np.errstate(all="ignore"):
        big = max((float(np.max(np.abs(np.asarray(c, float)), initial=0.0)) for c in q.terms.values()), default=0.0)
    if big <= COEFFICIENT_LIMIT:
        return q
    culprit = blame() if blame is not None else None
    where, value = (culprit[0], f" = {culprit[1]:g}") if culprit else ("model", "")
    raise ModelError(f"the model overflows floating point (its characteristic function has a coefficient of "
                     f"{big:.3g}, beyond {COEFFICIENT_LIMIT:g})"
                     + (f"; the most extreme parameter is {where}{value}: outside any physical range? check "
                        "the value and its units" if culprit else ""), where)


def _as_matrix(x, n: int, name: str) -> TFMatrix:
    if isinstance(x, TFMatrix):
        if x.shape != (n, n):
            raise ModelError(f"must be {n} x {n}, got {x.shape}", name)
        return x
    tf = as_tf(x)
    return TFMatrix.diag([tf] * n) if n > 1 else TFMatrix([[tf]])


@dataclass(frozen=True)
class CoupledSystem:
    """Extender, human, environment and compensators, coupled.

    Parameters
    ----------
    extender : Extender
    human : Human
    environment : Environment
    compensators : Compensators
    name : str
        A label for reports.
    delays : mapping, optional
        Values (s) of named delays; defaults to those the models carry.
    notes : tuple of str
        Statements from the model builders (linearisations, realisation poles).
    load : float
        Constant external force at the operating point (e.g. gravity ``-W``).
    excitation : str
        Which input drives the amplification ratio ``|f_en / f_eh|``:
        ``"u_h"`` (the human pushes a constrained environment, Part II Fig. 12)
        or ``"f_ext"`` (a load the human holds, Gadi et al. Fig. 8).
    blame : callable, optional
        Returns ``(path, value)`` of the parameter to name when ``Delta`` does not
        fit in floating point (the config loader passes its most extreme one).
    """

    extender: Extender
    human: Human
    environment: Environment
    compensators: Compensators
    name: str = ""
    delays: Mapping[str, float] = field(default_factory=dict)
    notes: tuple[str, ...] = ()
    load: float = 0.0
    excitation: str = "u_h"
    blame: Callable[[], tuple[str, float] | None] | None = field(default=None, compare=False, repr=False)

    def __post_init__(self):
        if self.excitation not in INPUTS:
            raise ModelError(f"must be one of {INPUTS}, got {self.excitation!r}", "excitation")
        merged = dict(self.human.delays)
        merged.update(self.delays)
        object.__setattr__(self, "delays", merged)

    # ------------------------------------------------------------ structure
    @property
    def n(self) -> int:
        """Degrees of freedom."""
        return self.extender.n

    def names(self, base: str) -> list[str]:
        return [base] if self.n == 1 else [f"{base}[{i}]" for i in range(self.n)]

    @cached_property
    def blocks(self) -> dict[str, TFMatrix]:
        n = self.n
        return {
            "G_e": self.extender.G_e,
            "S_eh": self.extender.S_eh,
            "S_en": self.extender.S_en,
            "S_h": _as_matrix(self.human.S_h, n, "human.S_h"),
            "E_n": _as_matrix(self.environment.E_n, n, "environment.E_n"),
            "H1": _as_matrix(self.compensators.H1, n, "compensator.H1"),
            "H2": _as_matrix(self.compensators.H2, n, "compensator.H2"),
        }

    @cached_property
    def diagram(self) -> SolvedDiagram:
        """The interconnection of Part I eqs 29-31 and Fig. 7, solved."""
        b = self.blocks
        n = self.n
        y, feh, fen, ue = (self.names(x) for x in SIGNALS)
        uh, fext = (self.names(x) for x in INPUTS)
        d = Diagram(inputs=uh + fext)
        for i in range(n):
            terms = {}
            for j in range(n):
                terms[ue[j]] = b["G_e"][i, j]
                terms[feh[j]] = b["S_eh"][i, j]
                terms[fen[j]] = b["S_en"][i, j]
            d.signal(y[i], terms)
        for i in range(n):
            d.signal(feh[i], {uh[i]: 1.0, **{y[j]: -b["S_h"][i, j] for j in range(n)}})
        for i in range(n):
            d.signal(fen[i], {fext[i]: 1.0, **{y[j]: -b["E_n"][i, j] for j in range(n)}})
        for i in range(n):
            terms = {}
            for j in range(n):
                terms[feh[j]] = b["H1"][i, j]
                terms[fen[j]] = b["H2"][i, j]
            d.signal(ue[i], terms)
        return d.solve()

    @cached_property
    def characteristic(self) -> QPoly:
        """``Delta(s)``: the characteristic (quasi-)polynomial of the interconnection.

        Refused (:class:`ModelError`) when a coefficient is not finite or beyond
        :data:`COEFFICIENT_LIMIT`, naming :attr:`blame`'s parameter."""
        return check_representable(self.diagram.characteristic, self.blame)

    def closed_loop(self, output: str, inp: str, cancel: bool = True) -> TF:
        """Closed-loop map ``output / inp`` (e.g. ``"f_en", "u_h"``).

        The map is ``N / Delta`` by Cramer's rule on the interconnection.  With
        ``cancel`` (the default) a factor ``s^k`` common to ``N`` and ``Delta`` is
        removed exactly: the position integrator of a velocity-controlled
        extender, which no force map sees (:attr:`hidden_integrators` says how
        many there are in the force maps).  ``cancel=False`` keeps ``N / Delta``.
        No other factor is cancelled (:meth:`state_space` gives minimal
        realisations).
        """
        t = self.diagram.tf(output, inp)
        return cancel_s(t) if cancel else t

    def freqresp(self, outputs, inputs, omega) -> np.ndarray:
        """Closed-loop frequency responses at ``omega`` (rad/s), shape ``(F, out, in)``."""
        return self.diagram.freqresp(outputs, inputs, 1j * np.asarray(omega, float), self.delays)

    def state_space(self, outputs=("y_e", "f_eh", "f_en"), inputs=("u_h", "f_ext")):
        """A minimal state-space realisation of closed-loop maps (delay-free systems).

        Returns a :class:`strongarm.realize.StateSpace` (``.to_control()`` gives a
        :class:`control.StateSpace`); modes that none of the chosen maps show are not
        in it (e.g. the position integrator when only forces are asked for).
        """
        from .realize import realize

        return realize([[self.closed_loop(o, i) for i in inputs] for o in outputs])

    @property
    def force_maps(self) -> list[tuple[str, str]]:
        outs = self.names("f_eh") + self.names("f_en")
        ins = self.names("u_h") + self.names("f_ext")
        return [(o, i) for o in outs for i in ins]

    # ------------------------------------------------------- cancellations
    @cached_property
    def hidden_integrators(self) -> int:
        """Exact roots at ``s = 0`` of ``Delta`` that every force map cancels.

        These are position modes that no force sees: the integrator of a
        velocity-controlled extender when ``S_h(0) = 0`` and ``E_n(0) = 0``.
        """
        k = s_factor(self.characteristic)
        if k == 0:
            return 0
        m = min(s_factor(self.diagram.numerator(o, i)) for o, i in self.force_maps)
        return min(k, m)

    @cached_property
    def force_characteristic(self) -> QPoly:
        """``Delta / s^k`` with the hidden integrators removed: the force loop."""
        return divide_s(self.characteristic, self.hidden_integrators)

    def cancellation_notes(self) -> list[str]:
        k = self.hidden_integrators
        if not k:
            return []
        return [
            f"{k} pole(s) at s = 0 cancel in every force map: the extender's position "
            "integrator is not fed back by any force (S_h(0) = 0 and E_n(0) = 0). The force loop "
            "is analysed without it; the position is marginally stable (it holds wherever the "
            "person leaves it and drifts under a constant force offset)."
        ]

    # ---------------------------------------------------------- variations
    def with_delays(self, **values: float) -> "CoupledSystem":
        d = dict(self.delays)
        for k, v in values.items():
            if k not in d:
                raise ModelError(f"unknown delay {k!r}; known: {sorted(d)}", "delays")
            d[k] = float(v)
        return CoupledSystem(
            self.extender, self.human, self.environment, self.compensators, self.name, d, self.notes, self.load, self.excitation
        )

    def all_notes(self) -> list[str]:
        out = list(self.notes) + list(self.environment.notes) + list(self.compensators.notes)
        out += self.cancellation_notes()
        return list(dict.fromkeys(out))

    def well_posed(self) -> None:
        """Raise :class:`ModelError` if a closed-loop map is improper (an ill-posed loop)."""
        deg = self.characteristic.degree
        for o in self.names("f_eh") + self.names("f_en") + self.names("y_e"):
            for i in self.names("u_h") + self.names("f_ext"):
                num = self.diagram.numerator(o, i)
                if num.degree > deg:
                    raise ModelError(
                        f"the closed-loop map {o}/{i} is improper (numerator degree {num.degree} > "
                        f"{deg}): the interconnection is ill-posed (e.g. an improper S_h or E_n "
                        "against an extender with too little roll-off)",
                        "system",
                    )


@dataclass(frozen=True, eq=False)
class QuasiPolynomialSystem:
    """A system known only by its characteristic quasi-polynomial (config ``[quasipolynomial]``).

    It has no blocks: the exact stability and the delay analyses apply; the
    small-gain condition, amplification and simulation do not.
    """

    characteristic: QPoly
    delays: Mapping[str, float]
    name: str = ""
    notes: tuple[str, ...] = ()

    @classmethod
    def from_terms(cls, terms, delays: dict, name: str = "") -> "QuasiPolynomialSystem":
        """``terms``: ``[(coefficients, {delay name: multiple}), ...]`` (terms with equal
        multiples add); ``delays``: the value (s) of each name."""
        names = tuple(sorted(delays))
        q = QPoly([0.0], names)
        for coeffs, multiples in terms:
            q = q + QPoly({tuple(int(multiples.get(n, 0)) for n in names): coeffs}, names)
        return cls(q, dict(delays), name)

    @property
    def n(self) -> int:
        return 1

    hidden_integrators = 0

    @property
    def force_characteristic(self) -> QPoly:
        return self.characteristic

    def cancellation_notes(self) -> list[str]:
        return []

    def all_notes(self) -> list[str]:
        return list(self.notes)

    def __getattr__(self, name: str):
        # Reached only for attributes this class lacks.  Those a CoupledSystem has (its blocks,
        # force maps, closed-loop maps...) are refused as "not applicable" (a user error, exit 2),
        # so no analysis written for block systems can fail on a [quasipolynomial] config with an
        # AttributeError; any other name is a plain AttributeError (a bug stays a bug).
        if not name.startswith("__") and name in _BLOCK_ATTRIBUTES:
            raise NotApplicableError(
                f"a [quasipolynomial] system has no blocks, so {name!r} (and what needs it) does not apply; "
                "only the stability and delay analyses do", "model")
        raise AttributeError(f"{type(self).__name__!r} object has no attribute {name!r}")

    def with_delays(self, **values: float) -> "QuasiPolynomialSystem":
        d = dict(self.delays)
        for k, v in values.items():
            if k not in d:
                raise ModelError(f"unknown delay {k!r}; known: {sorted(d)}", "delays")
            d[k] = float(v)
        return QuasiPolynomialSystem(self.characteristic, d, self.name, self.notes)


# What a block system has and a quasi-polynomial one does not (see QuasiPolynomialSystem.__getattr__).
_BLOCK_ATTRIBUTES = frozenset(
    n for n in set(dir(CoupledSystem)) | set(CoupledSystem.__dataclass_fields__)
    if not n.startswith("_") and n not in set(dir(QuasiPolynomialSystem)) | set(QuasiPolynomialSystem.__dataclass_fields__)
)
