"""``aftdo tune``: one tuning procedure for every controller family (docs/tuning.md).

``space.py`` (the tunable parameters of each family and their log-space
bounds), ``objective.py`` (the training cases and the cost), ``optimiser.py``
(seeded differential evolution and a +-30 % pattern search, one budget),
``procedure.py`` (the gains file with its provenance; ``--check``). The
shipped gains files are read by ``core.gainfiles``.
"""
