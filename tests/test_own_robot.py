"""A user's robot: packages its model names, where its base is welded, the
acceleration limits it carries (``drake:acceleration``).

The robot here is a two-joint arm written for the test, whose meshes live in
a package of its own (``package://otherpkg/...``), made in the test's folder.
"""

import json
import textwrap
from pathlib import Path

import numpy as np
import pytest
from pydrake.geometry import Mesh
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder

from tpdrake import cli
from tpdrake.config import PlantConfig, ScenarioError, apply_overrides, load_scenario
from tpdrake.drake.checks import check_scenario_models
from tpdrake.drake.robots import (
    acceleration_limits,
    add_robot,
    joint_limits,
    tip_frame,
)

# A tetrahedron, the smallest closed mesh.
TETRAHEDRON_OBJ = """\
v 0 0 0
v 0.04 0 0
v 0 0.04 0
v 0 0 0.04
f 1 3 2
f 1 2 4
f 1 4 3
f 2 3 4
"""


def two_joint_urdf(mesh_url: str, acceleration: str = 'drake:acceleration="6.5"') -> str:
    """A yaw joint, then a pitch joint carrying a 0.4 m link; tip at the link's end."""
    inertia = 'ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"'
    return textwrap.dedent(f"""\
        <robot name="two_joint" xmlns:drake="http://drake.mit.edu">
          <link name="base"/>
          <link name="turret">
            <inertial><mass value="1.0"/><inertia {inertia}/></inertial>
          </link>
          <link name="arm">
            <inertial><origin xyz="0.2 0 0"/><mass value="0.5"/><inertia {inertia}/></inertial>
            <visual><geometry><mesh filename="{mesh_url}"/></geometry></visual>
            <collision><geometry><mesh filename="{mesh_url}"/></geometry></collision>
          </link>
          <link name="tip"/>
          <joint name="yaw" type="revolute">
            <parent link="base"/><child link="turret"/><origin xyz="0 0 0.3"/>
            <axis xyz="0 0 1"/>
            <limit lower="-2" upper="2" velocity="2" effort="20" {acceleration}/>
          </joint>
          <joint name="pitch" type="revolute">
            <parent link="turret"/><child link="arm"/><axis xyz="0 1 0"/>
            <limit lower="-1.5" upper="1.5" velocity="2" effort="20" drake:acceleration="4"/>
          </joint>
          <joint name="tool" type="fixed">
            <parent link="arm"/><child link="tip"/><origin xyz="0.4 0 0"/>
          </joint>
          <transmission type="SimpleTransmission" name="yaw_drive">
            <actuator name="yaw_motor"/><joint name="yaw"/>
          </transmission>
          <transmission type="SimpleTransmission" name="pitch_drive">
            <actuator name="pitch_motor"/><joint name="pitch"/>
          </transmission>
        </robot>
        """)


@pytest.fixture
def arm_files(tmp_path) -> Path:
    """tmp_path/robot/arm.urdf whose mesh is package://otherpkg/meshes/link.obj, and the
    package itself in tmp_path/packages/otherpkg (no package.xml: the scenario maps it)."""
    package = tmp_path / "packages" / "otherpkg"
    (package / "meshes").mkdir(parents=True)
    (package / "meshes" / "link.obj").write_text(TETRAHEDRON_OBJ)
    (tmp_path / "robot").mkdir()
    (tmp_path / "robot" / "arm.urdf").write_text(
        two_joint_urdf("package://otherpkg/meshes/link.obj")
    )
    return tmp_path


def arm_scenario_yaml(model: Path, package_paths: str) -> str:
    return textwrap.dedent(f"""\
        name: two_joint
        plant:
          model: {model}
          {package_paths}
          tip_frame: tip
          time_step: 0.002
          kp: [20.0, 20.0]
          kd: [2.0, 2.0]
          start_posture: [0.0, 0.3]
        demonstrations:
          count: 4
          n_samples: 50
        trajectory:
          n_components: 2
        exploration:
          n_trials: 2
          # The tip of two joints reaches a surface, not the 3-D box of targets that
          # least_explored draws its candidates from (the reachability check refuses
          # them all): the paper's sampler, which needs no check.
          strategy: demonstrated
        task_model:
          n_components: 1
        """)


def arm_plant(config: PlantConfig) -> tuple[MultibodyPlant, object]:
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, time_step=0.002)
    robot = add_robot(plant, config)
    plant.Finalize()
    return plant, scene_graph, robot


# Packages: plant.package_paths, relative to the scenario file; ROS_PACKAGE_PATH.


def test_a_relative_package_folder_is_read_from_the_scenario_files_folder(
    arm_files, tmp_path, monkeypatch
):
    scenarios = arm_files / "scenarios"
    scenarios.mkdir()
    path = scenarios / "arm.yaml"
    path.write_text(
        arm_scenario_yaml(
            arm_files / "robot" / "arm.urdf", "package_paths: {otherpkg: ../packages/otherpkg}"
        )
    )
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)  # the working folder plays no part
    scenario = load_scenario(path)
    folder = Path(scenario.plant.package_paths["otherpkg"])
    assert folder.is_absolute() and folder == (arm_files / "packages" / "otherpkg").resolve()
    assert check_scenario_models(scenario).names == ("yaw", "pitch")
    # The mesh is the package's file, as visual and as collision geometry.
    plant, scene_graph, _ = arm_plant(scenario.plant)
    inspector = scene_graph.model_inspector()
    arm = plant.GetBodyByName("arm")
    geometries = [*plant.GetVisualGeometriesForBody(arm), *plant.GetCollisionGeometriesForBody(arm)]
    assert len(geometries) == 2
    for geometry in geometries:
        shape = inspector.GetShape(geometry)
        assert isinstance(shape, Mesh)
        assert Path(shape.source().path()) == folder / "meshes" / "link.obj"


def tip_position(q: np.ndarray) -> np.ndarray:
    """The two-joint arm's tip (N, 3) at postures q (N, 2), by hand: yaw about z at 0.3 m,
    then pitch about y, then 0.4 m along the link."""
    yaw, pitch = q[..., 0], q[..., 1]
    reach = 0.4 * np.cos(pitch)
    return np.stack([reach * np.cos(yaw), reach * np.sin(yaw), 0.3 - 0.4 * np.sin(pitch)], -1)


def write_demos(path: Path, start: np.ndarray, goals: np.ndarray, n_samples: int = 50) -> None:
    """Minimum-jerk joint paths from ``start`` to each goal posture, at rest at both ends."""
    s = np.linspace(0.0, 1.0, n_samples - 10)
    blend = np.concatenate([10 * s**3 - 15 * s**4 + 6 * s**5, np.ones(10)])[None, :, None]
    positions = start + blend * (goals[:, None, :] - start)
    np.savez(
        path, t=0.01 * np.arange(n_samples), positions=positions, task_params=tip_position(goals)
    )


def test_a_scenario_with_another_packages_mesh_runs(arm_files, capsys):
    """The whole command line on it: a diagram, and a learnt model from demonstrations."""
    path = arm_files / "arm.yaml"
    path.write_text(
        arm_scenario_yaml(
            arm_files / "robot" / "arm.urdf", "package_paths: {otherpkg: packages/otherpkg}"
        )
    )
    svg = arm_files / "arm.svg"
    assert cli.main(["diagram", str(path), "-o", str(svg)]) == 0, capsys.readouterr().err
    assert "<svg" in svg.read_text()
    demos = arm_files / "demos.npz"
    goals = np.array([[0.4, 0.5], [-0.4, 0.5], [0.3, 0.1], [-0.3, 0.1]])
    write_demos(demos, np.array([0.0, 0.3]), goals)
    model = arm_files / "model.npz"
    argv = ["learn", str(path), "--demos", str(demos), "--trials", "2", "-o", str(model)]
    assert cli.main(argv) == 0, capsys.readouterr().err
    assert model.is_file()
    capsys.readouterr()
    # Exported with the model's drake:acceleration limits, as if the scenario gave them.
    reports = []
    for extra in ([], ["--set", "plant.acceleration_limits=[6.5, 4.0]"]):
        trajectory = arm_files / f"trajectory{len(extra)}.npz"
        argv = ["reproduce", str(path), "--model", str(model), "--params", "0.3", "0.1", "0.2"]
        argv += ["--save-trajectory", str(trajectory), "--ignore-limits", *extra]
        assert cli.main(argv) == 0
        report = json.loads(capsys.readouterr().out)["saved_trajectory"]
        reports.append(report["peak_fraction_of_limits"])
    assert reports[0] == reports[1] and reports[0]["acceleration"] > 0
    # The hand-written kinematics is the model's.
    plant, _, robot = arm_plant(load_scenario(path).plant)
    context = plant.CreateDefaultContext()
    for q in goals:
        plant.SetPositions(context, robot, q)
        p_WT = plant.GetFrameByName("tip").CalcPoseInWorld(context).translation()
        np.testing.assert_allclose(p_WT, tip_position(q), atol=1e-12)


def test_an_unknown_package_is_one_line_naming_it_and_the_field(arm_files, capsys):
    path = arm_files / "arm.yaml"
    path.write_text(arm_scenario_yaml(arm_files / "robot" / "arm.urdf", ""))
    svg = arm_files / "arm.svg"
    code = cli.main(["diagram", str(path), "-o", str(svg)])
    err = capsys.readouterr().err
    assert code == 2, err
    (line,) = err.strip().splitlines()
    assert line.startswith("tpdrake diagram: error: ")
    assert "package 'otherpkg'" in line and "plant.package_paths" in line
    assert not svg.exists()


def test_a_missing_package_folder_is_named(arm_files):
    scenario = apply_overrides(
        load_scenario("wam"),
        [
            f"plant.model={arm_files / 'robot' / 'arm.urdf'}",
            f"plant.package_paths={{otherpkg: {arm_files / 'nowhere'}}}",
        ],
    )
    with pytest.raises(ScenarioError, match=r"plant\.package_paths\.otherpkg .* is not a folder"):
        check_scenario_models(scenario)


def test_packages_on_ros_package_path_are_found(arm_files, monkeypatch):
    (arm_files / "packages" / "otherpkg" / "package.xml").write_text(
        '<?xml version="1.0"?><package format="2"><name>otherpkg</name><version>0.0.0</version>'
        '<description>test</description><maintainer email="a@b.c">a</maintainer>'
        "<license>BSD</license></package>"
    )
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(arm_files / "packages"))
    config = PlantConfig(model=str(arm_files / "robot" / "arm.urdf"), tip_frame="tip")
    plant, _, _ = arm_plant(config)
    assert plant.HasBodyNamed("arm")


def test_the_project_package_name_cannot_be_remapped():
    with pytest.raises(ScenarioError, match=r"plant\.package_paths\.tpdrake is the project's"):
        apply_overrides(load_scenario("wam"), ["plant.package_paths={tpdrake: /tmp}"])


# Where the base is welded.


@pytest.mark.parametrize("rpy", [[0.0, 0.0, 0.0], [0.1, -0.2, 0.7]])
def test_a_moved_base_moves_the_tip_rigidly(rpy):
    """X_WT of the moved robot = X_WB X_WT of the robot at the origin, at any posture;
    without rotation the tip moves by exactly the offset."""
    offset = [0.25, -0.4, 0.1]
    at_origin = PlantConfig(model="package://tpdrake/wam4.urdf", tip_frame="wam_tool")
    moved = PlantConfig(
        model="package://tpdrake/wam4.urdf",
        tip_frame="wam_tool",
        base_position=offset,
        base_rpy=rpy,
    )
    X_WB = RigidTransform(RollPitchYaw(rpy), offset)
    plants = [arm_plant(config) for config in (at_origin, moved)]
    contexts = [plant.CreateDefaultContext() for plant, _, _ in plants]
    for q in np.random.default_rng(3).uniform(-1.0, 1.0, size=(5, 4)):
        tips = []
        for (plant, _, _), context, config in zip(
            plants, contexts, (at_origin, moved), strict=True
        ):
            plant.SetPositions(context, q)
            tips.append(tip_frame(plant, config).CalcPoseInWorld(context))
        expected = X_WB @ tips[0]
        np.testing.assert_allclose(tips[1].translation(), expected.translation(), atol=1e-12)
        np.testing.assert_allclose(
            tips[1].rotation().matrix(), expected.rotation().matrix(), atol=1e-12
        )
        if not any(rpy):
            np.testing.assert_allclose(
                tips[1].translation() - tips[0].translation(), offset, atol=1e-12
            )


def test_the_point_robot_stays_at_the_origin():
    with pytest.raises(ScenarioError, match=r"plant\.base_position must stay at the origin"):
        apply_overrides(load_scenario("reaching"), ["plant.base_position=[0.1, 0.0, 0.0]"])


# Acceleration limits: the scenario's, else the model's drake:acceleration.


def test_acceleration_limits_come_from_the_model_when_the_scenario_gives_none(arm_files):
    config = PlantConfig(
        model=str(arm_files / "robot" / "arm.urdf"),
        tip_frame="tip",
        package_paths={"otherpkg": str(arm_files / "packages" / "otherpkg")},
    )
    limits = joint_limits(config)
    np.testing.assert_array_equal(limits.acceleration, [6.5, 4.0])
    np.testing.assert_array_equal(acceleration_limits(config, limits), [6.5, 4.0])
    given = PlantConfig(**{**config.__dict__, "acceleration_limits": [1.0, 2.0]})
    np.testing.assert_array_equal(acceleration_limits(given, limits), [1.0, 2.0])


def test_no_acceleration_limit_anywhere_is_named_with_its_joint(arm_files):
    model = arm_files / "robot" / "partial.urdf"
    model.write_text(two_joint_urdf("package://otherpkg/meshes/link.obj", acceleration=""))
    config = PlantConfig(
        model=str(model),
        tip_frame="tip",
        package_paths={"otherpkg": str(arm_files / "packages" / "otherpkg")},
    )
    limits = joint_limits(config)
    assert np.isinf(limits.acceleration[0]) and limits.acceleration[1] == 4.0
    with pytest.raises(
        ScenarioError, match=r"plant\.acceleration_limits is empty .* joint\(s\) yaw: set"
    ):
        acceleration_limits(config, limits)


def test_built_in_scenarios_keep_their_own_acceleration_limits():
    for name in ("reaching", "wam", "push"):
        scenario = load_scenario(name)
        assert scenario.plant.acceleration_limits == [10.0] * scenario.n_dof


def test_sdformat_acceleration_limits_are_read(tmp_path):
    """SDFormat carries them as <axis><limit><drake:acceleration>."""
    model = tmp_path / "one_joint.sdf"
    model.write_text(
        textwrap.dedent("""\
        <?xml version="1.0"?>
        <sdf version="1.9" xmlns:drake="http://drake.mit.edu">
          <model name="one_joint">
            <link name="base"/>
            <link name="arm">
              <inertial><mass>1.0</mass>
                <inertia><ixx>0.01</ixx><iyy>0.01</iyy><izz>0.01</izz></inertia>
              </inertial>
            </link>
            <joint name="hinge" type="revolute">
              <parent>base</parent><child>arm</child>
              <axis><xyz>0 0 1</xyz>
                <limit><lower>-1</lower><upper>1</upper><effort>5</effort>
                  <velocity>2</velocity><drake:acceleration>3.5</drake:acceleration></limit>
              </axis>
            </joint>
          </model>
        </sdf>
        """)
    )
    config = PlantConfig(model=str(model), tip_frame="arm")
    limits = joint_limits(config)
    assert limits.names == ("hinge",)
    np.testing.assert_array_equal(limits.acceleration, [3.5])
    np.testing.assert_array_equal(acceleration_limits(config, limits), [3.5])
