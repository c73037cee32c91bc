"""Everything that runs in Drake.

Robots and scene objects, the trial diagrams with the DS-GMR LeafSystem
(:mod:`tpdrake.drake.systems`), the executor that runs exploration trials for
the learner, the demonstration teachers and planners, reachability checks,
trajectory export and Meshcat recordings.
"""
