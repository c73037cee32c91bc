"""tpdrake: task-parameterized movement skills learned from demonstration and
self-guided exploration (Bruno, Calinon & Caldwell, 2014), simulated in Drake.

Numerics (:mod:`tpdrake.gmm`, :mod:`tpdrake.trajectory`,
:mod:`tpdrake.task_model`, :mod:`tpdrake.learner`) import no Drake; only
:mod:`tpdrake.systems`, :mod:`tpdrake.diagrams`, :mod:`tpdrake.simulation`,
:mod:`tpdrake.recording`, :mod:`tpdrake.robots` (model loading and the
obstacle world) and :mod:`tpdrake.planning` (the WAM demonstration planner)
do; :mod:`tpdrake.evaluation` and :mod:`tpdrake.cli` import them lazily.
"""

__version__ = "0.1.0"
