"""Each stage's NaN/inf guard, one at a time: a non-finite value injected at that stage stops
the loop with the stage named, and nothing non-finite reaches a motor or the follower.
(`test_loop_hardening.py` covers the leader, IMU, follower and force stages of `TeleopLoop`.)"""

from __future__ import annotations

import numpy as np
import pytest

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.errors import NonFiniteError
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.robots.registry import get_spec
from acef.sim.follower import SimFollower
from acef.teleop.cartesian import CartesianCommand, CartesianLoop


def _hold(home, table):
    return [(2.0, home, "hold", 0.0)]


def _warm(loop, ticks: int = 20) -> None:
    for _ in range(ticks):
        loop.tick()


def _follower_finite(follower: SimFollower) -> bool:
    """What the follower was last commanded (its actuators) and its state are all finite."""
    d = follower.data
    return bool(np.isfinite(d.ctrl).all() and np.isfinite(d.qpos).all()
                and np.isfinite(d.qvel).all())


def test_a_non_finite_ik_solution_stops_the_loop_before_the_follower():
    system = build_sim_teleop("panda", ScriptedPlan(_hold))
    loop, rig = system.loop, system.rig
    _warm(loop)
    q = loop.ik.q.copy()
    q[3] = np.nan
    loop.ik.reset(q)  # a diverged solver state
    with pytest.raises(NonFiniteError) as err:
        loop.tick()
    assert err.value.stage == "ik" and "q_target" in str(err.value)
    assert rig.stopped and np.all(rig._tau == 0.0)
    assert _follower_finite(system.follower)


class _NanGlove:
    """A glove whose retargeting went bad: finite flexion, NaN joint targets."""

    def __init__(self, size: int):
        self.size = size

    def targets(self) -> np.ndarray:
        return np.full(self.size, np.nan)

    def closure(self) -> float:
        return 0.5

    def telemetry(self) -> dict:
        return {}


def test_non_finite_glove_targets_stop_the_loop_before_the_hand():
    with build_sim_teleop("panda-inspire", ScriptedPlan(_hold), hand_input="glove") as system:
        loop, rig = system.loop, system.rig
        _warm(loop)
        size = loop.hand_input.targets().size
        loop.hand_input = loop.gripper_input = _NanGlove(size)
        with pytest.raises(NonFiniteError) as err:
            loop.tick()
        assert err.value.stage == "leader/retarget" and "hand" in str(err.value)
        assert rig.stopped and np.all(rig._tau == 0.0)
        assert _follower_finite(system.follower)  # the hand's actuators too


def test_a_non_finite_joint_copy_reading_stops_the_loop_before_the_follower():
    system = build_sim_teleop("panda", ScriptedPlan(_hold), device="joint_copy",
                              feedback=None)
    loop, rig = system.loop, system.rig
    _warm(loop)
    rig.replica.data.qpos[2] = np.nan  # a bad read of the replica's third joint
    with pytest.raises(NonFiniteError) as err:
        loop.tick()
    assert err.value.stage == "leader" and "leader q" in str(err.value)
    assert rig.stopped
    assert _follower_finite(system.follower)
    assert np.isfinite(loop.targets.target).all()


class _Source:
    """A leader-less input (the keyboard's or SpaceMouse's interface) whose command can go bad."""

    def __init__(self) -> None:
        self.position, self.quat, self.gripper = np.zeros(3), np.array([1.0, 0, 0, 0]), 0.0

    def reset(self, position: np.ndarray, quat: np.ndarray) -> None:
        self.position, self.quat = position.copy(), quat.copy()

    def command(self, dt: float) -> CartesianCommand:
        return CartesianCommand(self.position.copy(), self.quat.copy(), self.gripper)


def _cartesian() -> tuple[CartesianLoop, _Source, SimFollower]:
    spec = get_spec("panda")
    source, follower = _Source(), SimFollower(spec)
    loop = CartesianLoop(source, follower, AugmentedIK(spec), FeedbackConfig(mode="paper"))
    _warm(loop)
    return loop, source, follower


@pytest.mark.parametrize("bad", ["position", "quat", "gripper"])
def test_a_non_finite_keyboard_or_spacemouse_command_stops_the_loop(bad):
    loop, source, follower = _cartesian()
    if bad == "position":
        source.position[1] = np.inf
    elif bad == "quat":
        source.quat[0] = np.nan
    else:
        source.gripper = np.nan
    with pytest.raises(NonFiniteError) as err:
        loop.tick()
    assert err.value.stage == "input"
    assert _follower_finite(follower)


def test_a_non_finite_follower_state_stops_the_cartesian_loop():
    loop, _, follower = _cartesian()
    follower.tcp_velocity = lambda: np.array([0.0, np.nan, 0.0])
    with pytest.raises(NonFiniteError) as err:
        loop.tick()
    assert err.value.stage == "follower"
    # the cue was not computed from it: the spring's speed is still a number
    assert np.isfinite(loop.cue.held_speed) and np.isfinite(loop.cue.state.force).all()
