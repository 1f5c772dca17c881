"""The glove profile end to end: the can lift with a dexterous hand, and its recording.

The README's figure is `acef demo --robot panda-inspire --hand glove --trials 20`; here a few
seeds keep the suite's time down.
"""

from __future__ import annotations

import json

import numpy as np
import pytest

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.dexterous import can_lift_trial
from acef.assembly.trial import run_trial
from acef.errors import InputError
from acef.record import DatasetReader
from acef.record.lerobot import export_lerobot
from acef.record.session import record_sim
from acef.robots import get_spec
from acef.sim.tasks.can_lift import CanLift


@pytest.mark.parametrize("seed", [0, 1])
def test_the_glove_grasps_and_holds_the_can(seed):
    result = can_lift_trial("panda-inspire", seed)
    assert result["success"], result
    assert result["max_lift_m"] >= 0.05 and result["held_s"] >= 2.0
    assert result["loop"]["hand_samples"] > 500  # the fingers came through the UDP stream
    assert result["loop"]["hand_stale_ticks"] == 0


def test_without_closing_the_fingers_the_can_stays_down():
    """The same person and plan with a hand that never closes: no lift, no success."""
    task = CanLift()
    rng = np.random.default_rng(0)

    def plan(home, table):
        return [(d, p, label, 0.0) for d, p, label, _ in task.operator_plan(home, table, rng)]

    with build_sim_teleop("panda-inspire", ScriptedPlan(plan), task, seed=0,
                          hand_input="glove") as system:
        result = run_trial(system, system.duration + 1.0)
    assert not result["success"] and result["max_lift_m"] < 0.02


def test_the_glove_needs_a_robot_with_a_hand():
    with pytest.raises(InputError, match="robot 'panda' has no dexterous hand.*panda-inspire"):
        build_sim_teleop("panda", ScriptedPlan(lambda home, table: [(0.1, home, "", 0.0)]),
                         hand_input="glove")


def test_hand_joints_and_finger_forces_are_recorded_and_exported_with_names(tmp_path):
    spec = get_spec("panda-inspire")
    summary = record_sim("panda-inspire", "can_lift", 1, tmp_path / "ds", rate_hz=20.0,
                         image_size=(24, 32), seed=0, progress=False, max_seconds=6.0,
                         hand_input="glove")
    assert summary["episodes"] == 1
    reader = DatasetReader(tmp_path / "ds")
    features = reader.features
    joints = list(spec.hand.joints)
    assert features["robot/hand_qpos"]["names"] == joints
    assert features["action/hand"]["names"] == joints
    assert features["force/fingers"]["names"] == ["thumb", "index", "middle", "ring", "pinky"]
    frames = reader.read_episode(reader.numbers[0])["frames"]
    fingers, hand_q, action = (frames[k] for k in ("force/fingers", "robot/hand_qpos",
                                                   "action/hand"))
    closed = np.flatnonzero(action[:, joints.index("joint_r_index_proximal")] > 1.0)
    assert closed.size, "the hand closed during the episode"
    assert hand_q[closed[-1], joints.index("joint_r_index_proximal")] > 0.5
    assert fingers[:closed[0]].max() < 0.5 < fingers[closed[-1]].max()  # touch once closed
    assert reader.episode_attrs(reader.numbers[0])["hand_input"] == "glove"

    export_lerobot(tmp_path / "ds", tmp_path / "lr", 20)
    info = json.loads((tmp_path / "lr" / "meta/info.json").read_text())["features"]
    assert info["observation.state"]["names"][-len(joints):] == [f"hand_qpos.{j}" for j in joints]
    assert info["action"]["names"][-len(joints):] == [f"hand.{j}" for j in joints]
    assert "fingers.index" in info["observation.environment_state"]["names"]
