"""Robust design: the most amplification that stays stable for every person of a set.

One concept per module, data flowing one way:
:mod:`.variables` (what may move) and :mod:`.uncertainty` (who wears it) ->
:mod:`.builder` (configs and systems per design and person) ->
:mod:`.requirements` and :mod:`.objectives` (what must hold, what is maximised) ->
:mod:`.adversary` (worst person) and :mod:`.search` (outer search) ->
:mod:`.certificate` (what was proved, checked and sampled) -> :mod:`.pareto` ->
:mod:`.output` (the designed config) and :mod:`.cli`.
"""
