"""Demonstrations of the example arm reaching targets, made with Drake's inverse kinematics.

Each demonstration reaches a target drawn in the scenario's box of targets
(``demonstrations.planner``: x and z ranges, |y| to either side): the final
posture is Drake's InverseKinematics for the tip at the target (within the
joint limits, its links 1 cm apart, as close to the start posture as it can
be), and the motion is a joint-space minimum-jerk path from
``plant.start_posture`` to it that then rests, so that every demonstration
starts where the trials start and ends at rest (docs/own_robot.md says why).
Its task parameters are where the final posture puts the tip.

    python examples/seven_dof/make_demos.py examples/seven_dof/seven_dof.yaml \\
        --count 10 -o demos.npz

writes the ``DEMOS.npz`` every ``tpdrake`` command takes with ``--demos``.
"""

import argparse
from pathlib import Path

import numpy as np
from pydrake.multibody.inverse_kinematics import (
    InverseKinematics,
    MinimumDistanceLowerBoundConstraint,
)
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph
from pydrake.solvers import Solve
from pydrake.systems.framework import DiagramBuilder

from tpdrake.config import Scenario, load_scenario
from tpdrake.drake.robots import add_obstacles, add_robot, tip_frame
from tpdrake.numerics.demonstrations import Demonstrations

SELF_CLEARANCE = 0.01
"""Smallest distance between the arm's links (and to the obstacles) at the final posture [m]."""

REST = 0.25
"""Share of each demonstration spent at rest at the end."""


class Arm:
    """The scenario's arm with its collision geometry, for IK and collision checks."""

    def __init__(self, scenario: Scenario):
        builder = DiagramBuilder()
        self.plant, self.scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.0)
        self.robot = add_robot(self.plant, scenario.plant)
        add_obstacles(self.plant, scenario.plant)
        self.plant.Finalize()
        self.diagram = builder.Build()
        self.context = self.diagram.CreateDefaultContext()
        self.plant_context = self.plant.GetMyMutableContextFromRoot(self.context)
        self.tip = tip_frame(self.plant, scenario.plant, self.robot)
        self.start = np.asarray(scenario.plant.start_posture, dtype=float)

    def final_posture(self, target: np.ndarray, tolerance: float) -> np.ndarray | None:
        """A collision-free posture whose tip lies within ``tolerance`` of ``target``."""
        ik = InverseKinematics(self.plant, self.plant_context, with_joint_limits=True)
        bound = np.full(3, tolerance / np.sqrt(3.0))
        ik.AddPositionConstraint(
            self.tip, np.zeros(3), self.plant.world_frame(), target - bound, target + bound
        )
        ik.prog().AddConstraint(
            MinimumDistanceLowerBoundConstraint(
                self.plant, SELF_CLEARANCE, self.plant_context, None, 0.05
            ),
            ik.q(),
        )
        ik.prog().AddQuadraticErrorCost(np.eye(self.start.size), self.start, ik.q())
        ik.prog().SetInitialGuess(ik.q(), self.start)
        result = Solve(ik.prog())
        return result.GetSolution(ik.q()) if result.is_success() else None

    def tip_position(self, q: np.ndarray) -> np.ndarray:
        self.plant.SetPositions(self.plant_context, self.robot, q)
        return self.tip.CalcPoseInWorld(self.plant_context).translation()

    def collides(self, path: np.ndarray) -> bool:
        """True when any posture of ``path`` (M, n) brings two geometries into contact."""
        query_context = self.scene_graph.GetMyContextFromRoot(self.context)
        for q in path[:: max(1, len(path) // 20)]:
            self.plant.SetPositions(self.plant_context, self.robot, q)
            query = self.scene_graph.get_query_output_port().Eval(query_context)
            if query.ComputePointPairPenetration():
                return True
        return False


def minimum_jerk(start: np.ndarray, goal: np.ndarray, n_samples: int) -> np.ndarray:
    """(n_samples, n) from ``start`` to ``goal``, at rest at both ends, then resting at ``goal``."""
    moving = n_samples - round(REST * n_samples)
    s = np.linspace(0.0, 1.0, moving)
    blend = np.concatenate([10 * s**3 - 15 * s**4 + 6 * s**5, np.ones(n_samples - moving)])
    return start + blend[:, None] * (goal - start)


def run(*, scenario: Scenario, count: int, seed: int, output: Path) -> Demonstrations:
    """``count`` demonstrations for ``scenario``, written to ``output``."""
    rng = np.random.default_rng(seed)
    arm = Arm(scenario)
    box = scenario.demonstrations.planner
    n_samples, dt = scenario.demonstrations.n_samples, scenario.demonstrations.dt
    paths, goals = [], []
    while len(paths) < count:
        side = 1.0 if len(paths) % 2 == 0 else -1.0  # left and right in turn
        target = np.array(
            [rng.uniform(*box.target_x), side * rng.uniform(*box.target_abs_y),
             rng.uniform(*box.target_z)]
        )  # fmt: skip
        final = arm.final_posture(target, box.target_tolerance)
        if final is None:
            continue
        path = minimum_jerk(arm.start, final, n_samples)
        if arm.collides(path):
            continue
        paths.append(path)
        goals.append(arm.tip_position(final))
    demos = Demonstrations(dt * np.arange(n_samples), np.array(paths), np.array(goals))
    demos.save(output)
    return demos


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("scenario", help="the arm's scenario YAML (from tpdrake init)")
    parser.add_argument("--count", type=int, default=10, help="number of demonstrations")
    parser.add_argument("--seed", type=int, default=0, help="random seed of the targets")
    parser.add_argument("-o", "--output", required=True, help="DEMOS.npz to write")
    args = parser.parse_args()
    demos = run(
        scenario=load_scenario(args.scenario),
        count=args.count,
        seed=args.seed,
        output=Path(args.output),
    )
    print(f"wrote {demos.n_demos} demonstrations ({demos.n_samples} samples) to {args.output}")


if __name__ == "__main__":
    main()
