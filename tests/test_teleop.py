"""The closed loop in simulation: the operator feels contact, weight and free motion."""

from __future__ import annotations

import numpy as np
import pytest

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.cue import touch_clearance
from acef.assembly.demo import run_demo
from acef.feedback import VELOCITY_TERMS, FeedbackConfig
from acef.robots import get_spec
from acef.robots.scene import TableLayout

LAYOUT = TableLayout()
TABLE = LAYOUT.table_top_in_base


def _run(system, seconds: float) -> dict[str, list]:
    """Tick and collect, per script label, the felt force (robot axes) and the leader torque."""
    out: dict[str, list] = {}
    for _ in range(round(seconds / system.loop.dt)):
        tick = system.loop.tick()
        felt = system.workspace.direction_to_robot(system.operator.hand.felt_force)
        out.setdefault(system.rig.label, []).append(
            (felt, tick.leader_torque, tick.feedback.force)
        )
    return out


def _press_plan(depths, hold_s=0.6):
    def plan(home, table):
        c = np.array([home[0], 0.0, table])
        steps = [(1.0, c + [0, 0, 0.03], "approach", 1.0)]
        for i, d in enumerate(depths):
            steps.append((0.6, c - [0, 0, d], f"go{i}", 1.0))
            steps.append((hold_s, c - [0, 0, d], f"hold{i}", 1.0))
        return steps
    return plan


def _mean_felt(log, label, last=300):
    return np.mean([f for f, _, _ in log[label][-last:]], axis=0)


@pytest.fixture(scope="module")
def press_log():
    """Three presses 2, 4 and 6 mm below the surface the fingers touch: inside the Panda's
    40 N contact limit, where the observer cue is proportional."""
    clearance = touch_clearance(get_spec("panda"))
    depths = [clearance + d for d in (0.002, 0.004, 0.006)]
    system = build_sim_teleop(get_spec("panda"), ScriptedPlan(_press_plan(depths)))
    return _run(system, system.duration)


def test_pressing_into_the_table_is_felt_as_a_growing_upward_force(press_log):
    up = [_mean_felt(press_log, f"hold{i}")[2] for i in range(3)]
    assert up[0] > 0.2, up
    assert up[0] < up[1] < up[2], up


def test_free_motion_feels_nearly_free():
    def plan(home, table):
        side = np.array([0.0, 0.15, 0.0])
        return [(0.5, home, "rest", 1.0), (0.6, home + side, "fast", 1.0),
                (0.6, home - side, "fast", 1.0), (0.6, home + side, "fast", 1.0),
                (0.5, home, "back", 1.0)]
    system = build_sim_teleop(get_spec("panda"), ScriptedPlan(plan))
    log = _run(system, system.duration)
    rendered = np.array([np.linalg.norm(r) for _, _, r in log["fast"]])
    assert np.sqrt(np.mean(rendered**2)) < 0.3


def _hold_payload(mass: float) -> float:
    """The follower holds a payload its controller does not know about (a grasped block)."""
    def plan(home, table):
        return [(1.5, home, "hold", 1.0)]
    system = build_sim_teleop(get_spec("panda"), ScriptedPlan(plan))
    follower = system.follower
    body = follower.model.site_bodyid[follower.index.tcp_site]
    follower.data.xfrc_applied[body, 2] = -mass * 9.81
    log = _run(system, 1.5)
    return float(_mean_felt(log, "hold")[2])


def test_heavier_payload_gives_a_larger_downward_cue():
    light, heavy = _hold_payload(0.5), _hold_payload(1.5)
    assert heavy < light < 0.0, (light, heavy)


def test_without_feedback_only_friction_and_inertia_are_felt(press_log):
    system = build_sim_teleop(
        get_spec("panda"), ScriptedPlan(_press_plan([0.01, 0.03, 0.05])),
        feedback=FeedbackConfig(enabled=False),
    )
    log = _run(system, system.duration)
    with_feedback = np.linalg.norm(_mean_felt(press_log, "hold2"))
    without = np.linalg.norm(_mean_felt(log, "hold2"))
    assert without < 0.05 * with_feedback, (without, with_feedback)


@pytest.mark.parametrize("robot", ["panda", "xarm7"])
def test_demo_feedback_follows_the_true_contact_force(robot, tmp_path):
    summary = run_demo(robot, out=tmp_path)
    cue = summary["cue"]
    assert cue["signed_correlation"]["r_z"] >= 0.8, cue["signed_correlation"]
    # felt at once where the touch is firm; a light first touch stays under the dead band
    # for a while (README, "Measuring the force cue"), but none goes unfelt
    onsets = cue["timing"]["onset"]
    assert onsets["missed"] == 0 and min(onsets["per_event_s"]) <= 0.02, cue["timing"]
    assert cue["free_motion"]["rms_N"] < 0.3 * summary["contact_feedback_mean_N"]
    assert cue["weight"]["slope_N_per_kg"] > 0.0
    assert (tmp_path / "summary.json").is_file() and (tmp_path / "demo.png").is_file()


@pytest.mark.parametrize("term", sorted(VELOCITY_TERMS))
def test_loop_is_stable_with_every_velocity_term(term):
    # a 2 s hold: exp(v / v_ref) at v_ref = 2 mm/s keeps the cue down while the follower still
    # creeps at a few mm/s, so its cue settles only after ~1.2 s (slowly, without ringing)
    system = build_sim_teleop(
        get_spec("panda"), ScriptedPlan(_press_plan([0.03], hold_s=2.0)),
        feedback=FeedbackConfig(mode="paper", velocity_term=term),
    )
    log = _run(system, system.duration)
    limit = system.loop.arm.torque_limit
    torques = np.array([t for entries in log.values() for _, t, _ in entries])
    assert np.all(np.isfinite(torques))
    assert np.all(np.abs(torques) <= limit + 1e-12)
    # holding the press: the rendered force settles instead of ringing or growing
    rendered = np.array([r for _, _, r in log["hold0"]])
    first, last = rendered[:300], rendered[-300:]
    assert np.std(last, axis=0).max() <= max(np.std(first, axis=0).max(), 0.05)
    assert np.linalg.norm(np.mean(last, axis=0)) > 0.2
