"""The robot registry, spec validation and scene building."""

from __future__ import annotations

import shutil
from pathlib import Path

import mujoco
import numpy as np
import pytest

from acef.robots import RobotIndex, SpecError, builtin_robots, compile_arm, get_spec
from acef.robots.scene import AGENTVIEW, ROBOT_PREFIX, TABLE, WRIST, compile_scene

DATA = Path(__file__).parent / "data"
ROBOTS = builtin_robots()
REQUIRED = {"panda", "xarm7", "xarm6", "ur5e", "kinova3", "iiwa", "sawyer", "jaco"}


def test_registry_has_the_paper_robots():
    assert set(ROBOTS) >= REQUIRED


@pytest.mark.parametrize("name", ROBOTS)
def test_scene_compiles_with_robot_table_cameras_and_gripper(name):
    spec = get_spec(name)
    model = compile_scene(spec)
    index = RobotIndex.find(model, spec, ROBOT_PREFIX)
    assert index.qpos.size == spec.dof
    assert model.camera(AGENTVIEW).id >= 0 and model.camera(ROBOT_PREFIX + WRIST).id >= 0
    assert model.geom(TABLE).id >= 0
    assert model.nlight >= 1
    if spec.gripper:
        assert index.gripper_actuators.size >= 1
    data = mujoco.MjData(model)
    data.qpos[index.qpos] = spec.home
    mujoco.mj_forward(model, data)
    tcp = data.site_xpos[index.tcp_site]
    assert tcp[2] > 0.8, "home TCP must be above the table top"
    assert -0.4 < tcp[0] < 0.4, "home TCP must be over the table"


@pytest.mark.parametrize("name", ROBOTS)
def test_ik_model_tcp_matches_scene_tcp(name):
    """The IK's arm-only model puts the TCP where the scene's gripper has its grip site."""
    spec = get_spec(name)
    arm = compile_arm(spec)
    scene = compile_scene(spec)
    arm_index, scene_index = RobotIndex.find(arm, spec), RobotIndex.find(scene, spec, ROBOT_PREFIX)
    arm_data, scene_data = mujoco.MjData(arm), mujoco.MjData(scene)
    rng = np.random.default_rng(0)
    for _ in range(3):
        q = spec.home + rng.uniform(-0.3, 0.3, spec.dof)
        arm_data.qpos[arm_index.qpos] = q
        scene_data.qpos[scene_index.qpos] = q
        mujoco.mj_kinematics(arm, arm_data)
        mujoco.mj_kinematics(scene, scene_data)
        offset = scene_data.site_xpos[scene_index.tcp_site] - arm_data.site_xpos[arm_index.tcp_site]
        np.testing.assert_allclose(offset, [-0.56, 0.0, 0.912], atol=1e-9)


def test_unknown_robot_names_the_valid_ones():
    with pytest.raises(SpecError, match="unknown robot 'franka'.*panda.*xarm7"):
        get_spec("franka")


def _write_variant(tmp_path: Path, source: str, edit) -> Path:
    text = (Path(__file__).parents[1] / "acef/robots/specs" / f"{source}.toml").read_text()
    path = tmp_path / "variant.toml"
    path.write_text(edit(text))
    return path


def test_missing_field_is_named(tmp_path):
    path = _write_variant(tmp_path, "panda", lambda t: t.replace('ee_frame = "right_hand"\n', ""))
    with pytest.raises(SpecError, match=r"missing field\(s\) \['ee_frame'\]"):
        get_spec(path)


def test_joint_missing_from_model_lists_valid_joints(tmp_path):
    path = _write_variant(tmp_path, "panda", lambda t: t.replace('"joint7"]', '"joint8"]'))
    with pytest.raises(SpecError, match="joint 'joint8' is not in model.*'joint7'"):
        compile_arm(get_spec(path))


def test_model_path_that_does_not_exist(tmp_path):
    path = _write_variant(
        tmp_path, "panda", lambda t: t.replace("robosuite:robots/panda/robot.xml", "nowhere.xml")
    )
    with pytest.raises(SpecError, match=r"nowhere.xml.*does not exist"):
        compile_arm(get_spec(path))


def test_wrong_vector_length_and_unknown_field(tmp_path):
    path = _write_variant(tmp_path, "ur5e", lambda t: t.replace("kp = [400.0, ", "kp = ["))
    with pytest.raises(SpecError, match="'kp' has 5 values; it needs 6"):
        get_spec(path)
    path = _write_variant(tmp_path, "ur5e", lambda t: "colour = 'red'\n" + t)
    with pytest.raises(SpecError, match=r"unknown field\(s\) \['colour'\]"):
        get_spec(path)


def test_user_spec_with_own_urdf_gets_motors(tmp_path):
    """A robot that is not built in: a spec beside the user's URDF, no code."""
    for name in ("user_arm.toml", "two_link_arm.urdf"):
        shutil.copy(DATA / name, tmp_path / name)
    spec = get_spec(tmp_path / "user_arm.toml")
    model = compile_scene(spec)
    index = RobotIndex.find(model, spec, ROBOT_PREFIX)
    np.testing.assert_allclose(index.torque_limits, spec.torque_limits)
    assert model.actuator(int(index.actuators[0])).name == ROBOT_PREFIX + "acef_motor_j1"


def test_urdf_without_torque_limits_is_refused(tmp_path):
    for name in ("user_arm.toml", "two_link_arm.urdf"):
        shutil.copy(DATA / name, tmp_path / name)
    spec_path = tmp_path / "user_arm.toml"
    spec_path.write_text(
        "\n".join(
            line for line in spec_path.read_text().splitlines() if "torque_limits" not in line
        )
    )
    with pytest.raises(SpecError, match="no actuator on joint 'j1'.*torque_limits"):
        compile_arm(get_spec(spec_path))


# --- dexterous hands -------------------------------------------------------------------------

HANDS = [n for n in ROBOTS if get_spec(n).hand is not None]


def test_registry_has_a_panda_with_an_inspire_hand_and_a_gr1_arm():
    assert {"panda-inspire", "gr1"} <= set(HANDS)


@pytest.mark.parametrize("name", HANDS)
def test_hand_joints_are_indexed_and_the_tcp_is_in_the_palm(name):
    """Every hand joint has its position actuator; the TCP sits between palm and fingers:
    closing the hand brings every fingertip body nearer to it."""
    spec = get_spec(name)
    model = compile_scene(spec)
    index = RobotIndex.find(model, spec, ROBOT_PREFIX)
    assert index.hand_qpos.size == index.hand_actuators.size == len(spec.hand.joints)
    data = mujoco.MjData(model)
    data.qpos[index.qpos] = spec.home

    def tip_distances(closure: float) -> np.ndarray:
        data.qpos[index.hand_qpos] = model.jnt_range[
            [list(model.jnt_qposadr).index(a) for a in index.hand_qpos], 1] * closure
        mujoco.mj_kinematics(model, data)
        tips = [model.jnt_bodyid[model.joint(f"{ROBOT_PREFIX}gripper_{f.joints[-1]}").id]
                for f in spec.hand.fingers.values()]
        return np.linalg.norm(data.xpos[tips] - data.site_xpos[index.tcp_site], axis=1)

    assert np.all(tip_distances(1.0) < tip_distances(0.0))


@pytest.mark.parametrize("name", HANDS)
def test_follower_hand_reaches_and_holds_its_targets(name):
    from acef.sim.follower import SimFollower

    follower = SimFollower(get_spec(name))
    hand_map = follower.hand_map
    goal = hand_map.closure(0.6)
    for _ in range(int(3.0 / follower.dt)):  # the hands' drives: kp 2, damping 1 (τ = 0.5 s)
        follower.set_hand(goal)
        follower.step(follower.spec.home, np.zeros(follower.spec.dof))
    # each position drive settles where its spring balances gravity on its finger link (the
    # vendor models' links are heavy: 0.1 kg Inspire, 0.5 kg Fourier)
    model, data = follower.model, follower.data
    dofs = [model.jnt_dofadr[j] for j in model.actuator_trnid[follower.index.hand_actuators, 0]]
    kp = model.actuator_gainprm[follower.index.hand_actuators, 0]
    np.testing.assert_allclose(follower.hand_q, goal - data.qfrc_bias[dofs] / kp,
                               atol=np.radians(1))
    assert np.max(np.abs(follower.hand_q - goal)) < np.radians(10)
    assert np.linalg.norm(follower.qd) < 1e-2


def test_gr1_keeps_only_its_right_arm_and_hand_joints():
    spec = get_spec("gr1")
    model = compile_scene(spec)
    names = {model.joint(j).name.removeprefix(ROBOT_PREFIX) for j in range(model.njnt)}
    assert names == set(spec.arm_joints) | {"gripper_" + j for j in spec.hand.joints}
    assert model.nu == spec.dof + len(spec.hand.joints)


def test_hand_joint_missing_from_the_model_lists_the_valid_ones(tmp_path):
    path = _write_variant(tmp_path, "panda-inspire",
                          lambda t: t.replace('flexion = "joint_r_ring_proximal"',
                                              'flexion = "joint_r_ring_base"'))
    with pytest.raises(SpecError, match=r"hand joint 'joint_r_ring_base' is not in "
                                        r"robosuite:grippers/inspire_right_hand.xml; valid hand "
                                        r"joints: \[.*'joint_r_ring_proximal'"):
        compile_scene(get_spec(path))


def test_bad_hand_specs_are_named(tmp_path):
    path = _write_variant(tmp_path, "panda-inspire", lambda t: t.replace(
        "joint_r_index_distal = 1.1235", "joint_r_index_distal = 1.5"))
    with pytest.raises(SpecError, match=r"coupling joint_r_index_distal = 1.5 · "
                                        r"joint_r_index_proximal leaves .* ratio of at most 1.123"):
        compile_scene(get_spec(path))
    path = _write_variant(tmp_path, "panda-inspire",
                          lambda t: t.replace('retarget = "joint"', 'retarget = "fancy"'))
    with pytest.raises(SpecError, match=r"retarget 'fancy' is unknown.*'joint', 'vector'"):
        get_spec(path)
    path = _write_variant(tmp_path, "panda-inspire",
                          lambda t: t.replace("[hand.fingers.pinky]", "[hand.fingers.toe]"))
    with pytest.raises(SpecError, match=r"\[hand.fingers\] must name some of"):
        get_spec(path)
    path = _write_variant(tmp_path, "panda", lambda t: t + t[t.index("[gripper]"):].replace(
        "[gripper]", "[hand]"))
    with pytest.raises(SpecError, match=r"\[hand\] lacks \['fingers'\]"):
        get_spec(path)
