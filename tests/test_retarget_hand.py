"""Finger retargeting: calibration, the joint and vector maps, coupling and limits, on the
Inspire (panda-inspire) and Fourier (gr1) hands' MuJoCo models."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest
from scipy.optimize import minimize_scalar

from acef.errors import InputError
from acef.retarget.hand import (
    HandCalibration,
    HandCalibrationMismatchError,
    HandMap,
    VectorRetargeter,
    human_curl,
    make_retargeter,
)
from acef.robots import get_spec
from acef.robots.model import compile_hand
from acef.robots.spec import FINGERS

OPEN = {"thumb": (0.05, 0.05, 0.05)} | {f: (0.05, 0.1, 0.05) for f in FINGERS[1:]}
FIST = {"thumb": (0.9, 0.6, 0.7)} | {f: (1.45, 1.65, 1.0) for f in FINGERS[1:]}
OPPOSITION = OPEN | {"thumb": (1.0, 0.15, 0.1)}
CALIBRATION = HandCalibration(OPEN, FIST, OPPOSITION)
FIVE_DEG = math.radians(5.0)


def between(t: float, a: dict = OPEN, b: dict = FIST) -> dict[str, np.ndarray]:
    return {f: np.asarray(a[f]) + t * (np.subtract(b[f], a[f])) for f in FINGERS}


def hands():
    """Both hands in both modes: (robot, mode)."""
    return [(r, m) for r in ("panda-inspire", "gr1") for m in ("joint", "vector")]


@pytest.fixture(scope="module", params=hands(), ids=lambda p: f"{p[0]}-{p[1]}")
def retargeter(request):
    robot, mode = request.param
    spec = get_spec(robot)
    hand = dataclasses.replace(spec.hand, retarget=mode)
    return make_retargeter(hand, compile_hand(spec), CALIBRATION)


def test_open_and_fist_reach_the_hands_open_and_closed_pose_within_5_degrees(retargeter):
    hand_map = retargeter.map
    opened = retargeter.targets(between(0.0))
    closed = retargeter.targets(between(1.0))
    np.testing.assert_allclose(opened, hand_map.lower, atol=FIVE_DEG)
    np.testing.assert_allclose(closed, hand_map.closure(1.0), atol=FIVE_DEG)
    # the closed pose is the joints' closed limits (upper here), coupling included
    np.testing.assert_allclose(hand_map.closure(1.0), hand_map.upper, atol=FIVE_DEG)


def test_intermediate_flexion_is_monotonic(retargeter):
    poses = np.array([retargeter.targets(between(t)) for t in np.linspace(0.0, 1.0, 41)])
    assert np.all(np.diff(poses, axis=0) >= -1e-9), "a joint opened while the hand closed"
    assert np.all(poses[-1] - poses[0] > 0.3), "every joint closes"


def test_coupled_joints_follow_their_driver_and_limits_hold(retargeter):
    hand_map, hand = retargeter.map, retargeter.map.hand
    rng = np.random.default_rng(3)
    for _ in range(200):  # anything a glove may send, beyond the fist and behind the open hand
        fingers = {f: rng.uniform(-1.0, 2.5, len(OPEN[f])) for f in FINGERS}
        targets = retargeter.targets(fingers)
        assert np.all(targets >= hand_map.lower - 1e-12)
        assert np.all(targets <= hand_map.upper + 1e-12)
        for spec in hand.fingers.values():
            driver = targets[hand_map.joints.index(spec.flexion)]
            for joint, ratio in spec.coupled:
                i = hand_map.joints.index(joint)
                assert targets[i] == pytest.approx(min(ratio * driver, hand_map.upper[i]))


def test_thumb_opposition_turns_the_thumb_without_curling_it():
    spec = get_spec("panda-inspire")
    retargeter = make_retargeter(spec.hand, compile_hand(spec), CALIBRATION)
    targets = retargeter.targets(between(1.0, OPEN, OPPOSITION))
    joints = retargeter.map.joints
    thumb = spec.hand.fingers["thumb"]
    upper = retargeter.map.upper
    assert targets[joints.index(thumb.opposition)] == pytest.approx(
        upper[joints.index(thumb.opposition)], abs=FIVE_DEG)
    assert targets[joints.index(thumb.flexion)] < FIVE_DEG
    assert CALIBRATION.thumb(OPPOSITION["thumb"]) == pytest.approx((0.0, 1.0))
    assert CALIBRATION.thumb(FIST["thumb"]) == pytest.approx((1.0, 1.0))


class FingerOnMujoco:
    """One robot finger's curl measured directly with MuJoCo (independently of the table):
    the tip is the distal mesh vertex farthest from the knuckle at the open pose."""

    def __init__(self, model, hand_map: HandMap, finger: str):
        self.model, self.map, self.data = model, hand_map, mujoco.MjData(model)
        spec = hand_map.hand.fingers[finger]
        self.k = hand_map.fingers.index(finger)
        self.joint = model.joint(spec.flexion).id
        self.body = int(model.jnt_bodyid[model.joint(spec.coupled[-1][0]).id])
        self.adr = [model.jnt_qposadr[model.joint(j).id] for j in hand_map.joints]
        self._pose(hand_map.driver_lower[self.k])
        d = self.data
        points = [d.geom_xpos[g] + model.mesh_vert[model.mesh_vertadr[model.geom_dataid[g]]:
                  model.mesh_vertadr[model.geom_dataid[g]] + model.mesh_vertnum[
                      model.geom_dataid[g]]] @ d.geom_xmat[g].reshape(3, 3).T
                  for g in np.flatnonzero(model.geom_bodyid == self.body)
                  if model.geom_dataid[g] >= 0]
        points = np.vstack(points)
        tip = points[np.argmax(np.linalg.norm(points - d.xanchor[self.joint], axis=1))]
        self.tip = d.xmat[self.body].reshape(3, 3).T @ (tip - d.xpos[self.body])
        self.open = self._vector()
        self.axis = d.xaxis[self.joint].copy()

    def _pose(self, driver: float) -> None:
        values = self.map.drivers_for(np.zeros(len(self.map.fingers)), 0.0)
        values[self.k] = driver
        self.data.qpos[self.adr] = self.map.joint_targets(values)
        mujoco.mj_kinematics(self.model, self.data)

    def _vector(self) -> np.ndarray:
        d = self.data
        return d.xpos[self.body] + d.xmat[self.body].reshape(3, 3) @ self.tip \
            - d.xanchor[self.joint]

    def curl(self, driver: float) -> float:
        self._pose(driver)
        v = self._vector()
        return abs(math.atan2(float(self.axis @ np.cross(self.open, v)), float(self.open @ v)))


@pytest.mark.parametrize("robot", ["panda-inspire", "gr1"])
def test_vector_mode_finds_the_driver_scipy_finds_on_the_kinematics(robot):
    """Each finger's driver minimises |robot fingertip curl − wanted curl|: scipy's bounded
    minimiser on MuJoCo's kinematics, run directly, lands on the same driver."""
    spec = get_spec(robot)
    model = compile_hand(spec)
    hand = dataclasses.replace(spec.hand, retarget="vector")
    retargeter = make_retargeter(hand, model, CALIBRATION)
    assert isinstance(retargeter, VectorRetargeter)
    hand_map = retargeter.map
    rng = np.random.default_rng(0)
    for finger in ("index", "pinky"):
        on_mujoco = FingerOnMujoco(model, hand_map, finger)
        k = hand_map.fingers.index(finger)
        for _ in range(3):
            fingers = between(0.0) | {finger: np.asarray(OPEN[finger]) + rng.uniform(
                0, 1, 3) * np.subtract(FIST[finger], OPEN[finger])}
            relative = fingers[finger] - np.asarray(OPEN[finger])
            wanted = retargeter.gain[finger] * human_curl(relative, retargeter.lengths[finger])
            best = minimize_scalar(lambda s, f=on_mujoco, w=wanted: (f.curl(s) - w) ** 2,
                                   bounds=(hand_map.driver_lower[k], hand_map.driver_upper[k]),
                                   method="bounded", options={"xatol": 1e-7})
            driver = retargeter.drivers(fingers)[k]
            assert driver == pytest.approx(best.x, abs=math.radians(0.5)), finger


def test_vector_mode_closes_less_for_fingertip_curl_than_the_joint_map():
    """A glove that bends only the distal joints points the human fingertip a little down: the
    vector map closes the robot finger to that direction, less than the joint map's mean."""
    spec = get_spec("panda-inspire")
    model = compile_hand(spec)
    joint = make_retargeter(spec.hand, model, CALIBRATION)
    vector = make_retargeter(dataclasses.replace(spec.hand, retarget="vector"), model,
                             CALIBRATION)
    distal_only = between(0.0) | {"index": np.array([0.05, 1.65, 1.0])}
    i = joint.map.joints.index("joint_r_index_proximal")
    assert vector.targets(distal_only)[i] < 0.8 * joint.targets(distal_only)[i]
    knuckle_only = between(0.0) | {"index": np.array([1.45, 0.1, 0.05])}
    assert vector.targets(knuckle_only)[i] > joint.targets(knuckle_only)[i]


def test_calibration_from_another_glove_is_refused_with_one_message():
    with pytest.raises(HandCalibrationMismatchError,
                       match=r"made with a glove sending .*'thumb': 3.* this glove sends "
                             r".*'thumb': 2.*calibrate this glove"):
        CALIBRATION.check_glove({"thumb": 2, **{f: 3 for f in FINGERS[1:]}})
    CALIBRATION.check_glove({f: 3 for f in FINGERS})
    with pytest.raises(InputError, match="finger 'ring' has 2 angles in pose 'fist'"):
        HandCalibration(OPEN, FIST | {"ring": (1.0, 1.0)}, OPPOSITION)
    with pytest.raises(InputError, match="finger 'middle' moved only"):
        HandCalibration(OPEN, FIST | {"middle": OPEN["middle"]}, OPPOSITION)
    with pytest.raises(InputError, match="opposition pose is not told apart"):
        HandCalibration(OPEN, FIST, OPEN | {"thumb": tuple(0.5 * np.add(OPEN["thumb"],
                                                                        FIST["thumb"]))})


def test_calibration_file_round_trip_and_bad_files(tmp_path):
    path = CALIBRATION.save(tmp_path / "acef" / "hand.json")
    loaded = HandCalibration.load(path)
    assert loaded == CALIBRATION
    assert loaded.flexion("index", between(0.5)["index"]) == pytest.approx(0.5)
    path.write_text('{"version": 1, "open": {}}')
    with pytest.raises(InputError, match="hand.json.*missing"):
        HandCalibration.load(path)
    with pytest.raises(InputError, match="does not exist"):
        HandCalibration.load(tmp_path / "none.json")
