"""Tasks: scripted solutions succeed, scripted blunders fail, seeds reproduce, forces are true.

Every solution and failure drives the Panda follower through the augmented IK with waypoints
(acef.sim.tasks.script.Driver), so the checks see the same physics a teleoperator would.
"""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from acef.robots import builtin_robots, get_spec
from acef.robots.scene import build_scene
from acef.sim.follower import SimFollower
from acef.sim.tasks import TASKS, Task, make_task
from acef.sim.tasks.script import Driver, box_yaw

TOP = 0.8  # table top (world z)
PRESS = TOP + 0.004  # Panda TCP height that presses the closed fingertips ~5 mm into the table
WIPE_TOP = 0.9  # robosuite's wipe table is higher
WIPE_PRESS = WIPE_TOP + 0.004


class Setup:
    """One task in one Panda scene, with a waypoint driver and pick-and-place moves."""

    def __init__(self, name: str, seed: int = 0, robot: str = "panda", **kwargs: object):
        spec = get_spec(robot)
        self.task = make_task(name, **kwargs)
        rng = np.random.default_rng(seed)
        scene = build_scene(spec, self.task.layout)
        self.task.build(scene, rng)
        self.follower = SimFollower(spec, self.task.layout, scene=scene)
        self.task.reset(self.model, self.data, rng)
        self.drive = Driver(self.follower, self.task)

    @property
    def model(self) -> mujoco.MjModel:
        return self.follower.model

    @property
    def data(self) -> mujoco.MjData:
        return self.follower.data

    def pos(self, body: str) -> np.ndarray:
        return self.data.xpos[self.model.body(body).id].copy()

    def success(self) -> bool:
        return self.task.success(self.model, self.data)

    def force(self) -> np.ndarray:
        return self.task.contact_force(self.model, self.data)

    def pick(self, body: str, lift: float = 0.12) -> None:
        p = self.pos(body)
        self.drive.move(p + [0, 0, 0.1], yaw=box_yaw(self.model, self.data, body), speed=0.5,
                        settle=0.1)
        self.drive.move(p, speed=0.25, settle=0.1)
        self.drive.grip(1.0, 0.3)
        self.drive.move(p + [0, 0, lift], speed=0.3, settle=0.05)

    def place(self, centre: np.ndarray, release: bool = True) -> None:
        """Lower the held block until its centre is at `centre`, then let go."""
        self.drive.move(centre + [0, 0, 0.08], yaw=0.0, speed=0.5, settle=0.2)
        self.drive.move(centre + [0, 0, 0.004], speed=0.1, settle=0.2)
        if release:
            self.drive.grip(0.0, 0.3)
            self.drive.move(centre + [0, 0, 0.08], speed=0.3, settle=0.05)

    def press_along(self, points: np.ndarray, speed: float = 0.15) -> None:
        """Touch down gently at the first point, then slide through the rest."""
        self.drive.grip(1.0, 0.1)
        self.drive.move(points[0] + [0, 0, 0.03], speed=0.5, settle=0.1)
        self.drive.move(points[0], speed=0.03, settle=0.1)
        self.drive.path(points[1:], speed=speed)
        self.drive.hold(0.3)  # the soft arm lags its target: let it reach the end


def mean_force(setup: Setup, seconds: float) -> np.ndarray:
    samples = []
    setup.drive.on_step = lambda: samples.append(setup.force())
    setup.drive.hold(seconds)
    setup.drive.on_step = None
    return np.mean(samples, axis=0)


# --- registry, protocol, seeds ---------------------------------------------------------------


def test_unknown_task_lists_valid_names():
    with pytest.raises(ValueError, match="valid tasks: lift, stack, wipe, box_stacking"):
        make_task("juggling")
    with pytest.raises(ValueError, match="forward_backward"):
        make_task("table_mopping", direction="diagonal")


def _signature(model: mujoco.MjModel, data: mujoco.MjData) -> np.ndarray:
    """Everything a reset may draw: object poses, masses, static body and geom positions."""
    return np.concatenate([data.qpos, model.body_mass, model.body_pos.ravel(),
                           model.geom_pos.ravel()])


@pytest.mark.parametrize("name", list(TASKS))
def test_randomisation_is_seeded(name):
    setup = Setup(name)
    assert isinstance(setup.task, Task)
    m, d = setup.model, setup.data
    signatures = []
    for seed in (1, 1, 2):
        setup.follower.reset()
        setup.task.reset(m, d, np.random.default_rng(seed))
        signatures.append(_signature(m, d))
    np.testing.assert_array_equal(signatures[0], signatures[1])
    if name == "table_mopping":  # a fixed layout: nothing to draw
        np.testing.assert_array_equal(signatures[0], signatures[2])
    else:
        assert not np.allclose(signatures[0], signatures[2])


def test_structural_draws_are_seeded():
    """Lift draws its cube's size when building, as robosuite does."""
    spec = get_spec("panda")

    def half(seed: int) -> np.ndarray:
        task = make_task("lift")
        task.build(build_scene(spec), np.random.default_rng(seed))
        return task.half

    np.testing.assert_array_equal(half(3), half(3))
    assert not np.allclose(half(3), half(4))
    assert np.all((half(5) >= 0.020) & (half(5) <= 0.022))


def test_box_stacking_masses_are_distinct_and_in_range():
    setup = Setup("box_stacking", seed=7)
    masses = setup.task.masses
    assert np.all((masses >= 0.1) & (masses <= 0.6))
    assert np.min(np.diff(np.sort(masses))) >= 0.05
    body_masses = [setup.model.body_mass[setup.model.body(n).id] for n in setup.task.blocks]
    np.testing.assert_allclose(body_masses, masses)


# --- the true contact force ------------------------------------------------------------------


def test_contact_force_is_zero_in_free_space():
    setup = Setup("table_mopping")
    setup.drive.hold(0.3)
    np.testing.assert_array_equal(setup.force(), np.zeros(3))


def test_contact_force_matches_a_push_on_the_table():
    """Hover the fingertips on the table, push the hand down with 20 N: the table pushes back."""
    setup = Setup("table_mopping")
    drive = setup.drive
    drive.grip(1.0, 0.1)
    drive.move([0.0, 0.0, TOP + 0.03], speed=0.5)
    drive.move([0.0, 0.0, TOP], speed=0.05, settle=0.5)  # presses: the TCP stops at contact
    contact_height = drive.tcp()[2]
    drive.move([0.0, 0.0, contact_height + 0.001], speed=0.05, settle=0.5)
    baseline = mean_force(setup, 0.2)
    assert abs(baseline[2]) < 1.0
    hand = setup.model.site_bodyid[setup.follower.index.tcp_site]
    setup.data.xfrc_applied[hand, :3] = [0.0, 0.0, -20.0]
    drive.hold(1.0)
    pushed = mean_force(setup, 0.3)
    assert pushed[2] - baseline[2] == pytest.approx(20.0, abs=2.0)
    assert np.linalg.norm(pushed[:2]) < 0.3 * pushed[2]


# --- robosuite's tasks -----------------------------------------------------------------------


def test_lift_solution_and_weight_in_hand():
    setup = Setup("lift", seed=1)
    assert not setup.success()
    setup.pick("cube", lift=0.12)
    assert setup.success()
    weight = setup.model.body_mass[setup.model.body("cube").id] * -setup.model.opt.gravity[2]
    setup.drive.hold(0.5)  # let the swing die out: the weight, not its acceleration
    held = mean_force(setup, 0.5)
    np.testing.assert_allclose(held, [0.0, 0.0, -weight], atol=0.1 * weight)
    assert setup.task.metrics()["success"] is True


def test_lift_fails_without_grasping_the_cube():
    setup = Setup("lift", seed=1)
    beside = setup.pos("cube") + [0.0, 0.08, 0.0]
    setup.drive.move(beside + [0, 0, 0.1], speed=0.5)
    setup.drive.move(beside, speed=0.25)
    setup.drive.grip(1.0, 0.3)
    setup.drive.move(beside + [0, 0, 0.12], speed=0.3)
    assert not setup.success()
    assert setup.task.metrics()["max_height_m"] < 0.04


def test_stack_solution_and_holding_on_fails():
    setup = Setup("stack", seed=2)
    setup.pick("cubeA")
    on_b = setup.pos("cubeB") + [0, 0, 0.025 + 0.02]
    setup.place(on_b, release=False)
    setup.drive.hold(0.3)
    assert not setup.success()  # still grasped
    setup.drive.grip(0.0, 0.3)
    setup.drive.move(on_b + [0, 0, 0.08], speed=0.3, settle=0.3)
    assert setup.success()


def test_wipe_solution_and_half_a_wipe():
    setup = Setup("wipe", seed=3)
    assert setup.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC  # robosuite's contacts
    assert setup.model.opt.impratio == 20.0
    path = np.c_[setup.task.markers, np.full(len(setup.task.markers), WIPE_PRESS)]
    half = len(path) // 2
    setup.press_along(path[:half], speed=0.1)
    assert 0.3 < setup.task.wiped_fraction < 0.8
    assert not setup.success()
    setup.drive.path(path[half:], speed=0.1)
    assert setup.task.wiped_fraction == 1.0
    assert setup.success()
    hidden = setup.model.geom_rgba[[setup.model.geom(f"marker{i}").id for i in range(100)], 3]
    assert np.all(hidden == 0.0)
    assert setup.task.metrics()["failure"] is None


def test_wipe_hovering_wipes_nothing():
    setup = Setup("wipe", seed=3)
    path = np.c_[setup.task.markers, np.full(len(setup.task.markers), WIPE_TOP + 0.02)]
    setup.press_along(path[::4], speed=0.2)
    assert setup.task.wiped_fraction == 0.0
    assert not setup.success()


def test_wipe_ends_when_a_joint_nears_its_limit_and_wipes_nothing_then():
    """robosuite's termination: turning the wrist to within 0.1 rad of joint 7's limit ends
    the episode, and the markers pressed on from then on stay."""
    setup = Setup("wipe", seed=3)
    start = np.r_[setup.task.markers[0], WIPE_TOP + 0.05]
    setup.drive.move(start, yaw=0.0, speed=0.3)
    assert setup.task.failure is None
    limit = setup.model.jnt_range[setup.model.joint("robot/joint7").id, 1]
    yaw = 0.0
    while setup.follower.q[6] < limit - 0.1 and yaw > -4.0:
        assert setup.task.failure is None, setup.follower.q[6]  # not yet near the limit
        yaw -= 0.05  # the tool turns clockwise seen from above: joint 7 turns positive
        setup.drive.move(start, yaw=yaw, speed=0.3, settle=0.05)
    assert setup.follower.q[6] >= limit - 0.1
    setup.drive.move(start, yaw=yaw, speed=0.3, settle=0.05)  # the task updates at 100 Hz
    assert setup.task.failure == "joint limit (joint7)"
    path = np.c_[setup.task.markers, np.full(len(setup.task.markers), WIPE_PRESS)]
    setup.drive.move(path[0], speed=0.03, settle=0.1)
    setup.drive.path(path[1:20], speed=0.1)
    assert setup.task.wiped_fraction == 0.0
    assert not setup.success() and setup.task.metrics()["failure"] == "joint limit (joint7)"


def test_wipe_counts_excess_force_time_in_seconds():
    """Time above the excess force is simulated seconds, though the task updates at 100 Hz
    (the old count added one physics step per update: a tenth of the time)."""
    setup = Setup("wipe", seed=3, excess_force=0.5)  # any firm press counts as excess here
    start = np.r_[setup.task.markers[0], WIPE_TOP + 0.03]
    setup.drive.grip(1.0, 0.1)
    setup.drive.move(start, speed=0.5)
    setup.drive.move(start - [0, 0, 0.03], speed=0.03, settle=0.2)  # pressing from here on
    before = setup.task.metrics()["excess_force_s"]
    setup.drive.hold(1.0)
    assert setup.task.metrics()["excess_force_s"] - before == pytest.approx(1.0, abs=0.05)


# --- box stacking ----------------------------------------------------------------------------

TOWER = np.array([0.12, 0.12, TOP + 0.025])


def _stack(setup: Setup, order: list[str]) -> None:
    for level, name in enumerate(order):
        setup.pick(name)
        setup.place(TOWER + [0, 0, 0.05 * level])
    setup.drive.move(TOWER + [0, 0, 0.3], speed=0.5, settle=0.3)


def test_box_stacking_solution_with_the_balance_tried():
    setup = Setup("box_stacking", seed=1)
    task, order = setup.task, setup.task.order()
    setup.pick(order[0])
    setup.place(task.scale.pan_centre(setup.model, setup.data, 0) + [0, 0, 0.025])
    setup.drive.hold(0.5)
    assert task.scale.tilt(setup.data) < -0.03  # the near pan went down
    _stack(setup, order)
    metrics = task.metrics()
    assert setup.success() and metrics["success"]
    assert metrics["scale_placements"] == 1
    assert metrics["scale_uses"] == 0  # one block alone weighs nothing against anything
    assert metrics["topples"] == 0


def test_a_scale_use_is_one_weighing_of_a_pair():
    setup = Setup("box_stacking", seed=1)
    task, order = setup.task, setup.task.order()

    def onto(pan: int, block: str) -> None:
        setup.pick(block)
        setup.place(task.scale.pan_centre(setup.model, setup.data, pan) + [0, 0, 0.025])
        setup.drive.hold(0.8)

    onto(0, order[0])
    onto(1, order[1])
    assert task.scale.tilt(setup.data) < 0.0  # the heavier, near, stays down
    assert task.metrics()["scale_uses"] == 1
    setup.pick(order[0])  # off the near pan: a pan is empty, nothing is weighed
    setup.place(TOWER)
    assert task.metrics()["scale_uses"] == 1
    onto(0, order[2])
    assert task.scale.tilt(setup.data) > 0.0  # now the far one is the heavier
    metrics = task.metrics()
    assert metrics["scale_uses"] == 2 and metrics["scale_placements"] == 3


def test_box_stacking_wrong_order_fails():
    setup = Setup("box_stacking", seed=1)
    order = setup.task.order()
    _stack(setup, [order[0], order[1], order[3], order[2]])
    top_block = setup.pos(order[2])
    assert top_block[2] > TOP + 0.15  # all four are stacked...
    assert not setup.success()  # ...but not lightest on top
    assert setup.task.metrics()["scale_uses"] == 0


def test_box_stacking_counts_a_knocked_off_block():
    setup = Setup("box_stacking", seed=1)
    order = setup.task.order()
    _stack(setup, order[:2])
    assert setup.task.metrics()["topples"] == 0
    second = setup.pos(order[1])
    setup.drive.grip(1.0, 0.1)
    setup.drive.move(second + [-0.12, 0, 0.01], speed=0.5, settle=0.1)
    setup.drive.move(second + [0.12, 0, 0.01], speed=0.4, settle=0.5)
    assert setup.pos(order[1])[2] < TOP + 0.04  # it fell to the table
    assert setup.task.metrics()["topples"] == 1
    assert not setup.success()


# --- box dragging ----------------------------------------------------------------------------


def _drag(setup: Setup, overshoot: float) -> None:
    task = setup.task
    block = task.block_position(setup.model, setup.data)
    handle = block + [0, 0, task.half[2] + task.handle_half[2] + 0.005]
    setup.drive.move(handle + [0, 0, 0.1], yaw=0.0, speed=0.5)
    setup.drive.move(handle, speed=0.15)
    setup.drive.grip(1.0, 0.3)
    goal_y = task.line_y + task.half[1] - overshoot
    setup.drive.move([handle[0], goal_y, handle[2]], speed=0.1, settle=0.5)
    setup.drive.grip(0.0, 0.3)
    setup.drive.move(setup.drive.target + [0, 0, 0.1], speed=0.3, settle=0.2)


def test_box_dragging_stop_at_the_line():
    setup = Setup("box_dragging", seed=4)
    _drag(setup, overshoot=0.0)
    metrics = setup.task.metrics()
    assert setup.success() and metrics["success"]
    assert -0.05 < metrics["stop_distance_m"] <= 0.002
    assert metrics["released"]


def test_box_dragging_pulling_over_the_obstacle_fails():
    setup = Setup("box_dragging", seed=4)
    _drag(setup, overshoot=0.15)
    metrics = setup.task.metrics()
    assert metrics["max_distance_m"] > 0.002
    assert not setup.success() and not metrics["success"]


def test_box_dragging_obstacle_is_hidden_and_lights_go_off_for_the_latter_half():
    lit = Setup("box_dragging", seed=4)
    dark = Setup("box_dragging", seed=4, lights_on=False)
    geom = lit.model.geom("drag_obstacle").id
    assert lit.model.geom_group[geom] >= 3 and lit.model.geom_rgba[geom, 3] == 0.0
    assert lit.model.geom_contype[geom] & 1  # but physical
    assert not lit.task.obstacle_visible() and not dark.task.obstacle_visible()
    assert Setup("box_dragging", show_line=True).task.obstacle_visible()
    assert np.all(dark.model.light_active == 1)  # lit while the block is on the near half
    for setup in (lit, dark):
        _drag(setup, overshoot=0.0)
    assert np.all(lit.model.light_active == 1) and lit.task.metrics()["dark_since_s"] is None
    assert np.all(dark.model.light_active == 0) and dark.model.vis.headlight.active == 0
    assert 0.0 < dark.task.metrics()["dark_since_s"] < dark.task.metrics()["time_s"]


# --- table mopping and practice --------------------------------------------------------------


def _line(tracker, height: float = PRESS) -> np.ndarray:
    return np.array([np.r_[tracker.start, height], np.r_[tracker.end, height]])


@pytest.mark.parametrize("direction", ["left_right", "forward_backward"])
def test_table_mopping_back_and_forth(direction):
    setup = Setup("table_mopping", direction=direction)
    there = _line(setup.task.line)
    setup.press_along(np.vstack([there, there[::-1]]))
    metrics = setup.task.metrics()
    assert setup.success() and metrics["success"]
    assert metrics["coverage"] >= 0.95 and metrics["passes"] == 2
    assert 0.05 < metrics["speed_mean_m_s"] < 0.2
    force = metrics["force"]
    assert 1.0 < force["mean_N"] < 60.0 and force["max_over_mean"] >= 1.0


def test_table_mopping_reports_the_force_without_the_touchdown():
    """A hard landing then a gentle stroke: the landing's peak is the maximum of all pressing
    samples but not of those after the touchdown (its first 0.5 s)."""
    setup = Setup("table_mopping")
    a, b = _line(setup.task.line)
    setup.drive.grip(1.0, 0.1)
    setup.drive.move(a + [0, 0, 0.03], speed=0.5, settle=0.1)
    setup.drive.move(a - [0, 0, 0.01], speed=0.3, settle=0.05)  # slams into the table
    setup.drive.move(a, speed=0.05, settle=0.4)
    setup.drive.path(np.array([b]), speed=0.15)
    metrics = setup.task.metrics()
    full, after = metrics["force"], metrics["force_after_touchdown"]
    assert full["max_N"] > 1.5 * after["max_N"]
    assert after["n"] < full["n"] and after["max_over_mean"] < full["max_over_mean"]


@pytest.mark.parametrize("direction", ["left_right", "forward_backward"])
def test_table_mopping_lifting_off_fails(direction):
    setup = Setup("table_mopping", direction=direction)
    a, b = _line(setup.task.line)
    up = [0, 0, 0.03]
    setup.press_along(np.array([a, a + 0.4 * (b - a), a + 0.4 * (b - a) + up,
                                a + 0.6 * (b - a) + up, a + 0.6 * (b - a), b]))
    metrics = setup.task.metrics()
    assert 0.6 < metrics["coverage"] < 0.95
    assert not setup.success() and not metrics["success"]


def test_practice_has_every_tasks_elements_and_succeeds_when_all_are_tried():
    setup = Setup("practice", seed=5)
    task = setup.task
    setup.press_along(_line(task.line, TOP - 0.004))  # the arm is softer out there: press deeper
    assert task.line.coverage >= 0.95 and not setup.success()  # the rest was not tried
    setup.drive.move(setup.drive.target + [0, 0, 0.1], speed=0.3)
    setup.drive.grip(0.0, 0.2)
    setup.pick("practice_block")
    setup.place(task.scale.pan_centre(setup.model, setup.data, 1) + [0, 0, 0.025])
    setup.drive.hold(0.3)
    assert task.metrics()["scale_placements"] == 1 and not setup.success()  # not dragged yet
    ridge = setup.model.geom("practice_ridge").id
    assert setup.model.geom_group[ridge] >= 3 and setup.model.geom_rgba[ridge, 3] == 0.0
    block = setup.pos("practice_drag_block")
    handle = block + [0, 0, task.drag_half[2] + task.handle_half[2] + 0.005]
    setup.drive.move(handle + [0, 0, 0.1], yaw=0.0, speed=0.5)
    setup.drive.move(handle, speed=0.15)
    setup.drive.grip(1.0, 0.3)
    setup.drive.move(handle + [0, -0.1, 0], speed=0.1, settle=0.3)
    setup.drive.grip(0.0, 0.3)
    setup.drive.move(setup.drive.target + [0, 0, 0.1], speed=0.3, settle=0.2)
    assert task.metrics()["dragged_m"] >= 0.05
    assert setup.success() and task.metrics()["success"]


# --- other robots ----------------------------------------------------------------------------


@pytest.mark.parametrize("robot", [r for r in builtin_robots() if r != "panda"])
def test_tasks_run_on_other_robots(robot):
    """Scene, reset and metrics do not depend on the Panda: hold home for a moment."""
    setup = Setup("box_stacking", seed=0, robot=robot)
    setup.drive.hold(0.05)
    assert np.all(np.isfinite(setup.force()))
    assert set(setup.task.metrics()) >= {"time_s", "success", "scale_uses", "topples"}


def test_a_person_on_wipe_meets_robosuites_table_too():
    """The keyboard/SpaceMouse session builds a task's scene on the task's own layout."""
    from acef.assembly.person import build_input_sim
    from acef.robots.scene import TableLayout
    from acef.sim.tasks.wipe import WIPE_LAYOUT

    class Still:
        """A person's input that never moves (the session only resets it here)."""

        def reset(self, *pose: object) -> None:
            pass

    sim = build_input_sim(get_spec("panda"), Still(), task="wipe")
    assert sim.follower.table_top_in_base == pytest.approx(WIPE_LAYOUT.table_top_in_base)
    assert sim.follower.table_top_in_base > TableLayout().table_top_in_base + 0.05
