"""The scenario: its schema, validation, loading and ``--set`` overrides.

A scenario (``diagrams/*.yaml``) describes one experiment: the robot and its
scene, the demonstrations, the method's settings and the evaluation. The
schema embeds the numerics' own settings and validates its choices against
the numerics' registries, so this layer sits above :mod:`tpdrake.numerics`.

- :mod:`tpdrake.config.schema`: the typed dataclasses (:class:`Scenario` and
  its parts), each field with its unit and meaning;
- :mod:`tpdrake.config.validation`: :func:`validate_scenario` and
  :func:`check_generator`, the checks a type cannot express;
- :mod:`tpdrake.config.loading`: :func:`scenario_path`, :func:`load_scenario`
  and :func:`apply_overrides` (``--set``);
- :mod:`tpdrake.config.writing`: :func:`~tpdrake.config.writing.scenario_yaml`,
  a scenario as a commented YAML file (``tpdrake init``).

Import the public names from here (``from tpdrake.config import Scenario``).
"""

from tpdrake.config.loading import SCENARIOS_DIR, apply_overrides, load_scenario, scenario_path
from tpdrake.config.plant_checks import DIAGNOSTICS_PERIOD
from tpdrake.config.schema import (
    CONTROL_MODES,
    DEMONSTRATION_OUTCOMES,
    GENERATORS,
    ROBUSTNESS_CASES,
    TEST_REGIONS,
    BoxObstacle,
    DemonstrationConfig,
    EvaluationConfig,
    ExplorationConfig,
    MeasurementConfig,
    PlannedReachConfig,
    PlannerSolverConfig,
    PlantConfig,
    PushDemoConfig,
    ReachabilityConfig,
    ReachingDemoConfig,
    RobustnessConfig,
    Scenario,
    ScenarioError,
    SceneObject,
    SimulationConfig,
    StrategyConfig,
    TaskModelConfig,
    TrajectoryConfig,
)
from tpdrake.config.validation import check_generator, validate_scenario

__all__ = [
    "CONTROL_MODES",
    "DEMONSTRATION_OUTCOMES",
    "DIAGNOSTICS_PERIOD",
    "GENERATORS",
    "ROBUSTNESS_CASES",
    "SCENARIOS_DIR",
    "TEST_REGIONS",
    "BoxObstacle",
    "DemonstrationConfig",
    "EvaluationConfig",
    "ExplorationConfig",
    "MeasurementConfig",
    "PlannedReachConfig",
    "PlannerSolverConfig",
    "PlantConfig",
    "PushDemoConfig",
    "ReachabilityConfig",
    "ReachingDemoConfig",
    "RobustnessConfig",
    "Scenario",
    "ScenarioError",
    "SceneObject",
    "SimulationConfig",
    "StrategyConfig",
    "TaskModelConfig",
    "TrajectoryConfig",
    "apply_overrides",
    "check_generator",
    "load_scenario",
    "scenario_path",
    "validate_scenario",
]
