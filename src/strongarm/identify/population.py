"""Several people: one fit each, then the population table the designer and batches take.

The table has one row per person (in the order the recordings were given) and
one column per parameter, named by its config path (``human.K``,
``human.d1``), the form ``strongarm design --people`` reads.  The population
is summarised by the range of the estimates and by the box that covers every
person's 95 % interval (the union, ``--human KEY=LO:HI`` form), which is what a
robust design should be checked against when each person is only known to
within their interval.
"""

from __future__ import annotations

import csv
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .fit import FitResult

__all__ = ["Population", "population", "write_people_csv"]


@dataclass(frozen=True)
class Population:
    """The fitted people.

    Attributes
    ----------
    keys : list of str
        Config paths (``human.K``), the columns of the table.
    rows : list of dict
        ``{key: value}`` per person.
    sources : list of str
        The recording of each row.
    estimate_range : dict of str -> (min, max)
        Range of the point estimates.
    covering : dict of str -> (lo, hi)
        The box covering every person's 95 % interval.
    notes : list of str
    """

    keys: list
    rows: list
    sources: list
    estimate_range: dict
    covering: dict
    notes: list = field(default_factory=list)

    def human_options(self) -> list[str]:
        """The covering box as ``KEY=LO:HI`` strings (``strongarm design --human``), free parameters only."""
        return [f"{k}={lo:.6g}:{hi:.6g}" for k, (lo, hi) in self.covering.items() if hi > lo]


def population(results: list[FitResult], sources: list[str]) -> Population:
    """Combine per-person fits of one model into a :class:`Population`."""
    if not results:
        raise InputError("no fits", "DATA")
    names = {r.model for r in results}
    if len(names) != 1:
        raise InputError(f"the fits use different models {sorted(names)}", "--model")
    r0 = results[0]
    if r0.model in ("human.impedance",) or r0.model.startswith("tf:") or not r0.block:
        raise InputError(f"a {r0.model} fit has no scalar config keys for a people table; fit a block model "
                         "(human.flesh_muscle, human.servo_reflex, actuator)", "--people-out")
    keys = [f"{r0.block}.{k}" for k in r0.parameters]
    rows, notes = [], []
    for r, src in zip(results, sources):
        rows.append({f"{r.block}.{k}": p.value for k, p in r.parameters.items()})
        if any(p.at_bound for p in r.parameters.values()):
            notes.append(f"{src}: a parameter is on a bound of its domain")
    rng = {k: (float(min(row[k] for row in rows)), float(max(row[k] for row in rows))) for k in keys}
    cover = {}
    for k in keys:
        name = k.split(".")[-1]
        los = [r.parameters[name].ci95[0] for r in results]
        his = [r.parameters[name].ci95[1] for r in results]
        cover[k] = (float(np.min(los)), float(np.max(his)))
    return Population(keys=keys, rows=rows, sources=list(sources), estimate_range=rng, covering=cover, notes=notes)


def write_people_csv(pop: Population, path) -> Path:
    """One row per person, one column per config key."""
    path = Path(path)
    with path.open("w", newline="") as fh:
        w = csv.writer(fh)
        w.writerow(pop.keys)
        for row in pop.rows:
            w.writerow([repr(float(row[k])) for k in pop.keys])
    return path
