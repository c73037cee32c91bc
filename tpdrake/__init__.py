"""tpdrake: task-parameterized movement skills learned from demonstration and
self-guided exploration (Bruno, Calinon & Caldwell, 2014), simulated in Drake.

Numerics (:mod:`tpdrake.numerics.gmm`, :mod:`tpdrake.numerics.trajectory`,
:mod:`tpdrake.numerics.task_model`, :mod:`tpdrake.learner`) import no Drake; only
:mod:`tpdrake.drake.systems`, :mod:`tpdrake.drake.diagrams`, :mod:`tpdrake.drake.simulation`,
:mod:`tpdrake.drake.recording`, :mod:`tpdrake.drake.robots` (model loading and the
obstacle world) and :mod:`tpdrake.drake.planning` (the WAM demonstration planner)
do; :mod:`tpdrake.campaign.evaluation` and :mod:`tpdrake.cli` import them lazily.
"""

__version__ = "0.1.0"
