"""tpdrake: task-parameterized movement skills learned from demonstration and
self-guided exploration (Bruno, Calinon & Caldwell, 2014), simulated in Drake.

Numerics (:mod:`tpdrake.gmm`, :mod:`tpdrake.trajectory`,
:mod:`tpdrake.task_model`, :mod:`tpdrake.learner`) import no Drake; only
:mod:`tpdrake.systems`, :mod:`tpdrake.diagrams`, :mod:`tpdrake.simulation`,
:mod:`tpdrake.recording` and :mod:`tpdrake.planning` do.
"""

__version__ = "0.1.0"
