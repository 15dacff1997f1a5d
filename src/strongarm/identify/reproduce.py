"""Part II App. A and the published arm parameters, identified back from their printed models.

The papers give fitted values, not the measurements they were fitted to, so
what can be reproduced is the step from a response to its parameters:

* Part II eq. A5 as printed, ``G_p = 533.7 / (s^2/729 + s/30.0 + 1)``
  (rad/s)/A, evaluated on Fig. A2's band (1-100 rad/s, 60 log-spaced bins) and
  fitted with the ``actuator`` model: ``K_q/D_m``, ``omega_e = sqrt(729) = 27``
  rad/s and ``zeta_e = 27/60 = 0.45`` (the seeds README: eq. 1 prints the
  denominator ``s^2 + s/729 + 30``, which these values do not support; A5 is used).
* Part II eqs 7-9 with the measured ``I_m1 = 200`` lbf/rad, ``gamma = 0.36``,
  ``phi = 1.5`` and no spring term (``kappa`` fixed at 0, as the paper states),
  0.5-100 rad/s.
* Gadi et al.'s arm: ``J, B, K, Gp, Gv`` from McIntyre & Bizzi (their ref. [12]),
  ``E = 920`` N/m from Pataky et al. (ref. [20]), ``la = 0.35`` m (fixed: not
  identifiable from ``S_h``), with reflex delays ``d1 = 25`` ms and ``d2 = 50`` ms
  (Gadi et al. give none: they study the delay as the unknown; with zero delays
  ``Gp`` and ``Gv`` merge with ``K`` and ``B`` and cannot be identified), 0.1-100 rad/s.

Each is evaluated by the project's block model and fitted noise-free; the table
gives the printed value, the identified one and the relative difference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .data import FrequencyData
from .fit import fit
from .models import make_model

__all__ = ["ReproRow", "appendix_a_rows"]


@dataclass(frozen=True)
class ReproRow:
    """One row of the reproduction table.

    Attributes
    ----------
    block : str
    quantity : str
    unit : str
    source : str
    printed : float
    identified : float
    rel_error : float
    note : str
    """

    block: str
    quantity: str
    unit: str
    source: str
    printed: float
    identified: float
    rel_error: float
    note: str = ""


def _rows(block, model, p_true, w, names, sources, fixed=None, note=""):
    H = model.response(np.asarray(p_true, float), w)
    r = fit(model, FrequencyData(w, H, source=block), fixed=fixed)
    out = []
    for name, src in zip(names, sources):
        i = model.index(name)
        v = r.parameters[name].value
        t = float(p_true[i])
        out.append(ReproRow(block, name, model.params[i].unit, src, t, v, abs(v - t) / abs(t) if t else abs(v), note))
    return out


def appendix_a_rows() -> list[ReproRow]:
    """The rows (see the module docstring)."""
    rows = []
    act = make_model("actuator")
    rows += _rows("G_p, Part II eq. A5", act, [533.7, 27.0, 0.45], np.logspace(0, 2, 60),
                  ["Kq_over_Dm", "omega_e", "zeta_e"],
                  ["Part II App. A (fitted to Fig. A2)", "eq. A5: s^2/729 -> sqrt(729)", "eq. A5: s/30.0 -> 27/60"])
    fm = make_model("human.flesh_muscle")
    rows += _rows("S_h, Part II eqs 7-9", fm, [200.0, 0.36, 1.5, 0.0], np.logspace(np.log10(0.5), 2, 60),
                  ["I_m1", "gamma", "phi"], ["Part II, measured flesh impedance", "Part II, muscle inertia",
                                             "Part II, muscle damping"], fixed={"kappa": 0.0},
                  note="kappa fixed at 0 (no spring term, as measured)")
    sr = make_model("human.servo_reflex")
    lit = "McIntyre & Bizzi via Gadi et al. [12]"
    rows += _rows("S_h, Gadi et al. eqs 3-7", sr, [0.1, 0.89, 4.0, 2.0, 0.3, 920.0, 0.35, 0.025, 0.05],
                  np.logspace(-1, 2, 200), ["J", "B", "K", "Gp", "Gv", "E", "d1", "d2"],
                  [lit] * 5 + ["Pataky et al. via Gadi et al. [20]", "illustrative (none published)",
                               "illustrative (none published)"], fixed={"la": 0.35},
                  note="la = 0.35 m fixed")
    return rows
