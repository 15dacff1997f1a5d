"""Robust design: the most amplification that stays stable for every person of a set.

One concept per module, data flowing one way:
:mod:`.variables` (what may move, indexed zeros/poles included) and
:mod:`.uncertainty` (who wears it) -> :mod:`.builder` (configs and systems per
design and person) -> :mod:`.requirements` and :mod:`.objectives` (what must
hold, what is maximised) -> :mod:`.adversary` (worst person) and :mod:`.search`
(outer search) -> :mod:`.certificate` (what was checked, how, and what was only
sampled) -> :mod:`.pareto` -> :mod:`.output` (the designed config),
:mod:`.reproduce` (rows for docs/reproduction.md) and :mod:`.cli`.
"""
