"""Measured-looking frequency responses for the tests: the servo-reflex arm's S_h (Gadi et al.
eqs 3-7) evaluated with the project's block model (solved by its diagram, not the identification's
closed form), with relative complex noise, written as the CSV `strongarm identify` reads."""

from __future__ import annotations

import csv

import numpy as np

from strongarm.models import human as Hm

#: the servo-reflex arm's parameters, in the order of :func:`strongarm.models.human.servo_reflex`
KEYS = ("J", "B", "K", "Gp", "Gv", "E", "la", "d1", "d2")


def servo_frf_csv(path, params, rng: np.random.Generator, noise: float = 0.005, w=None) -> None:
    """Write ``w_rad_s, re, im`` of ``S_h(jw) (1 + noise (n1 + j n2))`` for ``params`` (a sequence in
    :data:`KEYS` order), 200 log-spaced frequencies in [0.1, 316] rad/s unless ``w`` is given."""
    w = np.logspace(-1, 2.5, 200) if w is None else np.asarray(w, float)
    h = Hm.servo_reflex(*params)
    S = h.S_h.freqresp(w, h.delays)
    S = S * (1 + noise * (rng.standard_normal(w.size) + 1j * rng.standard_normal(w.size)))
    with open(path, "w", newline="") as f:
        wr = csv.writer(f)
        wr.writerow(["w_rad_s", "re", "im"])
        wr.writerows([repr(float(a)), repr(float(b.real)), repr(float(b.imag))] for a, b in zip(w, S))
