"""Everything that runs in Drake.

Its modules, each importing only from those above it in this list (and from
the layers below ``drake/``):

- :mod:`~tpdrake.drake.robots`: the robot model in a plant, the obstacle
  boxes, the tip and elbow frames, joint limits;
- :mod:`~tpdrake.drake.distances`: robot-obstacle signed distances and their
  cheap lower bounds;
- :mod:`~tpdrake.drake.boxes`: corners of the obstacle boxes, for drawing them (numpy);
- :mod:`~tpdrake.drake.objects`: scene objects and the measured point;
- :mod:`~tpdrake.drake.checks`: a scenario checked against its model files;
- :mod:`~tpdrake.drake.systems`: the DS-GMR LeafSystem;
- :mod:`~tpdrake.drake.diagrams`: the trial diagram;
- :mod:`~tpdrake.drake.diagnostics`: what a trial did, from its logged states;
- :mod:`~tpdrake.drake.simulation`: the executor that runs trials for the learner;
- :mod:`~tpdrake.drake.postures`: arm postures by IK, clear of obstacles and of itself;
- :mod:`~tpdrake.drake.pushing`, :mod:`~tpdrake.drake.planning`: the push
  teacher and the arm planner;
- :mod:`~tpdrake.drake.teachers`: a scenario's demonstrations by its generator;
- :mod:`~tpdrake.drake.demonstration_checks`: the user's demonstrations against the scenario;
- :mod:`~tpdrake.drake.reachability`: reachable task parameters;
- :mod:`~tpdrake.drake.trajectory_limits`, :mod:`~tpdrake.drake.export`: a
  trajectory against the robot's limits, trajectories for the real arm;
- :mod:`~tpdrake.drake.recording`: Meshcat recordings;
- :mod:`~tpdrake.drake.arm_scenario`: a scenario for a user's arm from its model (``tpdrake init``).
"""
