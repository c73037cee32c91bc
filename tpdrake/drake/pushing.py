"""The push task's teacher: a closed-loop pushing controller in Drake, and its demonstrations.

A demonstration of the push task is what a user's kinesthetic recording
would be: the fingertips' path (the pusher's measured positions, (M, 3)) and
where the box actually ended (its centre's x, y after the motion and the
settling), not the goal the teacher aimed at. The teacher pushes through
Drake contact, in the same plant the trials run in (``diagrams/push.yaml``),
with the pusher's fork of two fingertips on the box's back face (the face
toward -x; pushes go ahead, toward +x):

1. approach (``approach_time``): a minimum-jerk move from the start posture
   to ``approach_gap`` behind the middle of the back face, at
   ``push_height``;
2. push (``push_time``): a minimum-jerk move from there to where the
   fingertips would touch the box standing at the goal, the same
   bell-shaped timing for every distance (as the reaching task's
   demonstrations), corrected closed-loop: the compliant fingertips lag
   their reference while the box slides and the box slips sideways along
   the fork, so the reference moves on at ``feedback_gain`` times the box's
   lag (x, y) behind where the planned move would put it (integral action);
3. hold the planned end, still corrected, until the end of the motion.

The controller reads the box's position from the plant state every plant
step and outputs the desired fingertip state for the PD-controlled joints.

.. pydrake_system::

    name: PushTeacher
    input_ports:
    - plant_state
    output_ports:
    - desired_state
"""

from dataclasses import dataclass, field
from typing import cast

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.geometry import Box, Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role, Sphere
from pydrake.multibody.plant import MultibodyPlant
from pydrake.multibody.tree import ModelInstanceIndex
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import (
    BasicVector,
    Context,
    Diagram,
    DiagramBuilder,
    DiscreteValues,
    LeafSystem,
)
from pydrake.trajectories import PiecewisePolynomial

from tpdrake.config import PushDemoConfig, Scenario
from tpdrake.drake.diagrams import add_explicit_control, add_implicit_control, add_plant
from tpdrake.drake.objects import BodyCheck, MeasuredPoint
from tpdrake.numerics.demonstrations import DemonstrationError, Demonstrations, minimum_jerk


@dataclass(frozen=True)
class PushGeometry:
    """What the teacher knows of the shapes, read from the plant's collision geometry.

    Attributes
    ----------
    half_width : float
        Half the box's extent along x [m].
    fingertip_radius : float
        Radius of the pusher's spherical fingertips [m].
    """

    half_width: float
    fingertip_radius: float

    @property
    def contact_offset(self) -> float:
        """Distance along x from the box centre to the fingertips' centres touching it [m]."""
        return self.half_width + self.fingertip_radius


def read_push_geometry(
    plant: MultibodyPlant, scene_graph, robot: ModelInstanceIndex, point: MeasuredPoint
) -> PushGeometry:
    """The box's half width and the fingertip radius from the proximity geometry.

    The box is the measured body's largest ``Box`` shape; the fingertips are
    the robot's ``Sphere`` shapes (all of one radius).
    """
    inspector = scene_graph.model_inspector()
    assert point.body is not None

    def shapes(body) -> list:
        frame = plant.GetBodyFrameIdOrThrow(body.index())
        return [inspector.GetShape(g) for g in inspector.GetGeometries(frame, Role.kProximity)]

    boxes = [s for s in shapes(point.body) if isinstance(s, Box)]
    robot_shapes = [s for b in plant.GetBodyIndices(robot) for s in shapes(plant.get_body(b))]
    radii = {s.radius() for s in robot_shapes if isinstance(s, Sphere)}
    if not boxes or len(radii) != 1:
        raise ValueError(
            "the pushing teacher needs a Box collision shape on measurement.body and spherical "
            "fingertips of one radius on the robot"
        )
    largest = max(boxes, key=lambda b: b.width() * b.depth())
    return PushGeometry(half_width=0.5 * largest.width(), fingertip_radius=radii.pop())


@dataclass(frozen=True, eq=False)
class PushPlan:
    """The per-demonstration parameter of :class:`PushTeacher`.

    Attributes
    ----------
    goal : array, shape (2,)
        Where the box should end (x, y) [m].
    start : array, shape (3,)
        The fingertips' start position (the tool frame) [m].
    approach_end : array, shape (3,)
        Where the approach ends, behind the box [m].
    push_end : array, shape (2,)
        Where the push ends: the fingertips touching the box at the goal (x, y) [m].
    box_start : array, shape (2,)
        The box centre at the start (x, y) [m].
    replay : PiecewisePolynomial or None
        When given, the teacher replays these fingertip positions (3 rows)
        instead of pushing (time 0 = the trial's start; held after its end).
    """

    goal: np.ndarray
    start: np.ndarray
    approach_end: np.ndarray
    push_end: np.ndarray
    box_start: np.ndarray
    replay: PiecewisePolynomial | None = field(default=None, repr=False)


class PushTeacher(LeafSystem):
    """The closed-loop pushing controller (see the module docstring).

    Discrete state ``[r (3), v (3), c (2)]``: the desired fingertip position
    and velocity, and the integrated correction (x, y) [m], updated every
    ``period``. ``desired_state`` is ``[r; v]``. The plan
    (:class:`PushPlan`) is an abstract parameter set per demonstration with
    :meth:`SetPlan`.
    """

    def __init__(
        self, plant: MultibodyPlant, point: MeasuredPoint, config: PushDemoConfig, period: float
    ):
        super().__init__()
        assert point.body is not None
        self._config = config
        self._period = period
        # The box's x, y in the plant state: a free body's positions are
        # [quaternion (4), position (3)].
        self._box_xy = point.body.floating_positions_start() + 4 + np.arange(2)
        self._state_port = self.DeclareVectorInputPort("plant_state", plant.num_multibody_states())
        self._state_index = self.DeclareDiscreteState(8)
        rest = np.zeros(3)
        empty = PushPlan(np.zeros(2), rest, rest, np.zeros(2), np.zeros(2))
        self._plan_index = self.DeclareAbstractParameter(AbstractValue.Make(empty))
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._desired_port = self.DeclareVectorOutputPort(
            "desired_state", 6, self._calc_desired, prerequisites_of_calc={self.xd_ticket()}
        )

    def get_desired_state_output_port(self):
        return self._desired_port

    def get_plant_state_input_port(self):
        return self._state_port

    def SetPlan(self, context: Context, plan: PushPlan) -> None:
        """Set the plan and start the fingertip reference at rest at ``plan.start``."""
        context.get_mutable_abstract_parameter(self._plan_index).set_value(plan)
        state = np.concatenate([plan.start, np.zeros(5)])
        context.SetDiscreteState(int(self._state_index), state)

    def GetPlan(self, context: Context) -> PushPlan:
        """The current :class:`PushPlan`."""
        parameter = context.get_abstract_parameter(self._plan_index)
        value = parameter.get_value()  # type: ignore[func-returns-value]  # stub says None
        return cast(PushPlan, value)

    def _update(self, context: Context, discrete_state: DiscreteValues) -> None:
        plan = self.GetPlan(context)
        index = int(self._state_index)
        state = context.get_discrete_state(index).get_value().copy()
        t = context.get_time() + self._period
        if plan.replay is not None:
            state[:6] = _replayed(plan.replay, t)
        elif t <= self._config.approach_time:
            state[:6] = self._approach(plan, t)
        else:
            state = self._push(context, plan, state, t)
        discrete_state.set_value(index, state)

    def _approach(self, plan: PushPlan, t: float) -> np.ndarray:
        """Minimum-jerk reference [r, v] (6,) from the start to the approach's end at ``t``."""
        duration = self._config.approach_time
        s = min(t / duration, 1.0)
        rate = 30.0 * s**2 * (1.0 - s) ** 2 / duration
        move = plan.approach_end - plan.start
        return np.concatenate([plan.start + minimum_jerk(np.array(s)) * move, rate * move])

    def _push(self, context: Context, plan: PushPlan, state: np.ndarray, t: float) -> np.ndarray:
        """The reference [r, v, c] (8,) at ``t`` during the push and the hold."""
        config, h = self._config, self._period
        progress = min((t - config.approach_time) / config.push_time, 1.0)
        phase = float(minimum_jerk(np.array(progress)))
        xy = plan.approach_end[:2] + phase * (plan.push_end - plan.approach_end[:2])
        # Where the planned move would have put the box (touching it from behind).
        planned = np.array(
            [
                max(plan.box_start[0], xy[0] + plan.goal[0] - plan.push_end[0]),
                plan.box_start[1] + phase * (plan.goal[1] - plan.box_start[1]),
            ]
        )
        box = np.asarray(self._state_port.Eval(context))[self._box_xy]
        correction = state[6:8] + h * config.feedback_gain * (planned - box)
        r = np.array([xy[0] + correction[0], xy[1] + correction[1], plan.approach_end[2]])
        return np.concatenate([r, (r - state[:3]) / h, correction])

    def _calc_desired(self, context: Context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(int(self._state_index)).get_value()[:6])


def _replayed(trajectory: PiecewisePolynomial, t: float) -> np.ndarray:
    """Position and velocity (6,) of a replayed path at ``t``, held after its end."""
    if t >= trajectory.end_time():
        return np.concatenate([trajectory.value(trajectory.end_time())[:, 0], np.zeros(3)])
    return np.concatenate([trajectory.value(t)[:, 0], trajectory.EvalDerivative(t, 1)[:, 0]])


@dataclass(frozen=True, eq=False)
class TeacherDiagram:
    """The teacher's diagram: the trial plant with :class:`PushTeacher` as its reference."""

    diagram: Diagram
    plant: MultibodyPlant
    robot: ModelInstanceIndex
    teacher: PushTeacher
    point: MeasuredPoint
    geometry: PushGeometry
    visualizer: MeshcatVisualizer | None


def build_teacher_diagram(scenario: Scenario, meshcat: Meshcat | None = None) -> TeacherDiagram:
    """The trial plant (robot, table, box) driven by the pushing teacher.

    As :func:`tpdrake.drake.diagrams.build_trial_diagram` but with the teacher in
    place of the DS-GMR system, under the same joint control.
    """
    builder = DiagramBuilder()

    # The robot and the world, as in a trial.
    plant, scene_graph, robot = add_plant(builder, scenario)
    point = MeasuredPoint(plant, scenario, robot)
    if not point.is_body:
        raise ValueError("the pushing teacher needs measurement.body (the box to push)")
    geometry = read_push_geometry(plant, scene_graph, robot, point)

    # The teacher reads the whole plant state (the box) and commands the fingertips.
    teacher = PushTeacher(plant, point, scenario.demonstrations.push, scenario.plant.time_step)
    builder.AddNamedSystem("push_teacher", teacher)
    builder.Connect(plant.get_state_output_port(), teacher.get_plant_state_input_port())

    # Joint PD control with gravity feed-forward, as in a trial.
    if scenario.plant.control == "explicit":
        add_explicit_control(
            builder, scenario, plant, robot, teacher.get_desired_state_output_port()
        )
    else:
        add_implicit_control(
            builder, scenario, plant, robot, teacher.get_desired_state_output_port()
        )

    visualizer = None
    if meshcat is not None:
        visualizer = MeshcatVisualizer.AddToBuilder(
            builder, scene_graph, meshcat, MeshcatVisualizerParams(publish_period=1 / 32)
        )
    diagram = builder.Build()
    diagram.set_name(f"tpdrake_{scenario.name}_teacher")
    return TeacherDiagram(diagram, plant, robot, teacher, point, geometry, visualizer)


@dataclass(frozen=True, eq=False)
class PushDemonstration:
    """One run of the teacher.

    Attributes
    ----------
    goal : array, shape (2,)
        The goal the teacher aimed at [m].
    positions : array, shape (M, 3)
        The fingertip's positions at the demonstration's sample times [m].
    outcome : array, shape (len(dims),)
        The box's measured goal coordinates after the motion and settling [m].
    check : BodyCheck
        The box's displacement, tilt, drop and the failure reason ("" if none).
    box_positions : array, shape (M, 3)
        The box centre at the sample times [m].
    """

    goal: np.ndarray
    positions: np.ndarray
    outcome: np.ndarray
    check: BodyCheck
    box_positions: np.ndarray


class PushTeacherRunner:
    """Runs the teacher (or replays a path) in one diagram, reused for every demonstration.

    Parameters
    ----------
    scenario : Scenario
        ``demonstrations`` (sampling, the teacher's settings), ``plant``,
        ``measurement`` and ``simulation.settle``.
    """

    def __init__(self, scenario: Scenario, meshcat: Meshcat | None = None):
        self.scenario = scenario
        self.teacher_diagram = build_teacher_diagram(scenario, meshcat)
        parts = self.teacher_diagram
        self.simulator = Simulator(parts.diagram)
        self._context = self.simulator.get_mutable_context()
        self._default_context = self._context.Clone()
        self._plant_context = parts.plant.GetMyMutableContextFromRoot(self._context)
        self._teacher_context = parts.teacher.GetMyMutableContextFromRoot(self._context)
        config = scenario.demonstrations
        self.times = config.dt * np.arange(config.n_samples)
        self.start = np.asarray(scenario.plant.start_posture, dtype=float)
        self.box_start = parts.point.position(self._plant_context).copy()

    def plan(self, goal: np.ndarray) -> PushPlan:
        """The plan for a goal (x, y) [m]: approach behind the box, push to behind the goal."""
        goal = np.asarray(goal, dtype=float)
        config = self.scenario.demonstrations.push
        box = self.box_start[:2].copy()
        offset = self.teacher_diagram.geometry.contact_offset
        approach_end = np.array([box[0] - offset - config.approach_gap, box[1], config.push_height])
        push_end = goal - [offset, 0.0]
        if push_end[0] <= approach_end[0]:
            raise ValueError(f"push goal {goal.tolist()} is not ahead of the box at {box.tolist()}")
        return PushPlan(goal, self.start, approach_end, push_end, box)

    def demonstrate(self, goal: np.ndarray) -> PushDemonstration:
        """Push toward ``goal`` (x, y) [m]; record the fingertip path and the box's outcome."""
        return self._run(self.plan(goal))

    def replay(self, positions: np.ndarray) -> PushDemonstration:
        """Replay fingertip positions (M, 3) sampled at the demonstration times.

        The path (a C2 cubic spline through the samples, at rest at both ends)
        is the desired state of the same PD-controlled fingertip.
        """
        positions = np.asarray(positions, dtype=float)
        spline = PiecewisePolynomial.CubicWithContinuousSecondDerivatives(
            self.times.tolist(),
            [p.reshape(3, 1) for p in positions],
            np.zeros((3, 1)),
            np.zeros((3, 1)),
        )
        start, box = positions[0], self.box_start[:2]
        return self._run(PushPlan(box, start, start, box, box, replay=spline))

    def _run(self, plan: PushPlan) -> PushDemonstration:
        parts = self.teacher_diagram
        self._context.SetTimeStateAndParametersFrom(self._default_context)
        parts.teacher.SetPlan(self._teacher_context, plan)
        parts.plant.SetPositions(self._plant_context, parts.robot, plan.start)
        X_W_start = parts.point.pose(self._plant_context)
        self.simulator.Initialize()
        positions = np.empty((self.times.size, 3))
        boxes = np.empty((self.times.size, 3))
        for k, t in enumerate(self.times):
            if k > 0:
                self.simulator.AdvanceTo(t)
            positions[k] = parts.plant.GetPositions(self._plant_context, parts.robot)
            boxes[k] = parts.point.position(self._plant_context)
        self.simulator.AdvanceTo(self.times[-1] + self.scenario.simulation.settle)
        outcome = parts.point.goal(self._plant_context).copy()
        check = parts.point.check(X_W_start, self._plant_context)
        assert check is not None
        return PushDemonstration(plan.goal, positions, outcome, check, boxes)


def sample_push_goals(
    config: PushDemoConfig, box_start: np.ndarray, rng: np.random.Generator, count: int
) -> np.ndarray:
    """Goals (count, 2): the box's start plus offsets uniform in the forward and sideways ranges.

    Parameters
    ----------
    box_start : array, shape (2,) or (3,)
        The box centre at the start (x, y, ...) [m].
    """
    forward = rng.uniform(*config.goal_forward, size=count)
    sideways = rng.uniform(*config.goal_sideways, size=count)
    return np.asarray(box_start, dtype=float)[:2] + np.column_stack([forward, sideways])


def generate_push_demonstrations(
    scenario: Scenario, count: int, rng: np.random.Generator
) -> Demonstrations:
    """``count`` demonstrations of the pushing teacher toward random goals.

    Task parameters are the box's measured final position (the scenario's
    ``measurement.dims``, Np = 2 for x, y), not the goals. A push that
    leaves the box untouched, tipped over or off the table is redone with a
    new goal, up to ``demonstrations.push.max_attempts`` times.

    Raises
    ------
    DemonstrationError
        A demonstration failed every attempt (the message gives the reasons).
    """
    runner = PushTeacherRunner(scenario)
    config = scenario.demonstrations.push
    positions, outcomes = [], []
    for index in range(count):
        reasons = []
        for _ in range(config.max_attempts):
            goal = sample_push_goals(config, runner.box_start, rng, 1)[0]
            demo = runner.demonstrate(goal)
            if not demo.check.failure:
                positions.append(demo.positions)
                outcomes.append(demo.outcome)
                break
            reasons.append(f"goal {np.round(goal, 3).tolist()}: {demo.check.failure}")
        else:
            raise DemonstrationError(
                f"push demonstration {index} failed {config.max_attempts} times ("
                + "; ".join(reasons)
                + "); check demonstrations.push and the scene"
            )
    return Demonstrations(
        t=runner.times, positions=np.array(positions), task_params=np.array(outcomes)
    )
