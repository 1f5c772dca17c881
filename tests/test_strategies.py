"""Simulated operators: they act only through the leader, see only camera snapshots, and
their one policy per task does what the paper's users did with the senses it has (feel a
block's weight, feel a stall, weigh on the balance when numb)."""

from __future__ import annotations

import itertools
import logging
import sys
import types

import mujoco
import numpy as np
import pytest

from acef.assembly.builder import DEVICES, TaskOperator, build_sim_teleop
from acef.assembly.trial import run_trial
from acef.feedback.spring import FeedbackConfig
from acef.operator.strategies import SENSES, Strategy, behaviour_for
from acef.operator.strategies.box_stacking import DOUBT_Z, FELT_FLOOR_N
from acef.sim.cameras import SceneCameras
from acef.sim.follower import SimFollower
from acef.sim.model_error import EXACT
from acef.sim.tasks import TaskBase, make_task

logging.getLogger("acef.teleop").setLevel(logging.ERROR)  # missed deadlines are not at issue


def _system(task: str, senses: str, **kwargs):
    return build_sim_teleop("panda", TaskOperator(senses), task, **kwargs)


def _tick_until(system, done, max_seconds: float) -> None:
    model, data = system.follower.model, system.follower.data
    for _ in range(round(max_seconds / system.loop.dt)):
        system.loop.tick()
        system.task.step_metrics(model, data)
        if done():
            return
    raise AssertionError("condition not reached in time")


OPERATOR = "acef.operator"


def _everything_held_by(root):
    """Every object `root` can get to: attributes, containers, closures, the frames of its
    generators (a strategy's locals), bound methods, and the module globals and class
    attributes of the operator's own code (`acef.operator.*`: a strategy could stash the task
    there); not other modules, nor classes and functions themselves (code shared by everyone)."""
    seen, stack, code = set(), [root], set()

    def own_code(name: str | None, namespace) -> None:
        if name and name.startswith(OPERATOR) and (name, id(namespace)) not in code:
            code.add((name, id(namespace)))
            stack.extend(vars(namespace).values())

    while stack:
        obj = stack.pop()
        if id(obj) in seen or isinstance(obj, type | types.ModuleType | types.CodeType):
            continue
        seen.add(id(obj))
        yield obj
        if isinstance(obj, types.FunctionType):
            own_code(obj.__module__, sys.modules[obj.__module__])
        elif isinstance(obj, types.GeneratorType) and obj.gi_frame is not None:
            name = obj.gi_frame.f_globals.get("__name__")
            own_code(name, sys.modules[name])
        else:
            own_code(type(obj).__module__, sys.modules[type(obj).__module__])
            own_code(type(obj).__module__, type(obj))
        if isinstance(obj, dict):
            stack += list(obj.keys()) + list(obj.values())
        elif isinstance(obj, list | tuple | set | frozenset):
            stack += list(obj)
        elif isinstance(obj, types.FunctionType):
            stack += [c.cell_contents for c in obj.__closure__ or ()] + list(obj.__defaults__ or ())
        elif isinstance(obj, types.MethodType):
            stack += [obj.__self__, obj.__func__]
        elif isinstance(obj, types.GeneratorType):
            if obj.gi_frame is not None:
                stack += list(obj.gi_frame.f_locals.values())
            if obj.gi_yieldfrom is not None:
                stack.append(obj.gi_yieldfrom)
        elif isinstance(obj, np.ndarray):
            continue
        else:
            stack += list(getattr(obj, "__dict__", {}).values())
            stack += [getattr(obj, k) for k in getattr(type(obj), "__slots__", ())
                      if hasattr(obj, k)]


SIMULATOR = (mujoco.MjModel, mujoco.MjData, mujoco.MjSpec, TaskBase, SimFollower, SceneCameras)


@pytest.mark.parametrize("device", DEVICES)
def test_the_operator_cannot_reach_the_simulator(device, monkeypatch):
    """Mid-task (generators suspended, views taken), nothing the operator holds leads to a
    MuJoCo model or data, the task (its hidden masses) or the cameras' source."""
    feedback = FeedbackConfig(enabled=device == "acef")
    system = _system("box_stacking", "force" if device == "acef" else "vision", seed=2,
                     device=device, feedback=feedback)
    _tick_until(system, lambda: system.operator.label in ("weigh", "read scale"), 40.0)
    held = list(_everything_held_by(system.operator))
    assert len(held) > 100  # the walk does go deep: vision, touch, strategy, its locals
    assert any(isinstance(o, types.GeneratorType) for o in held)
    reached = [type(o).__name__ for o in held if isinstance(o, SIMULATOR)]
    assert reached == []
    # the walk finds the simulator where there is a path to it: from the rig, which has one,
    # and through a global of the operator's code, had a strategy stashed the model there
    assert any(isinstance(o, mujoco.MjData) for o in _everything_held_by(system.rig))
    strategy = next(o for o in held if isinstance(o, Strategy))
    monkeypatch.setattr(sys.modules[type(strategy).__module__], "_stash",
                        {"seen": [system.follower.model]}, raising=False)
    assert any(isinstance(o, mujoco.MjModel) for o in _everything_held_by(system.operator))


@pytest.mark.parametrize("strategy", SENSES)
def test_operator_acts_only_through_the_leader(strategy, monkeypatch):
    """The operator holds no follower, and the follower is stepped once per loop tick only."""
    system = _system("lift", strategy, seed=3)
    assert not any(isinstance(o, SimFollower) for o in _everything_held_by(system.operator))
    calls = {"step": 0, "grip": 0}
    step, grip = system.follower.step, system.follower.set_gripper

    def counted_step(*args, **kwargs):
        calls["step"] += 1
        return step(*args, **kwargs)

    def counted_grip(*args, **kwargs):
        calls["grip"] += 1
        return grip(*args, **kwargs)

    monkeypatch.setattr(system.follower, "step", counted_step)
    monkeypatch.setattr(system.follower, "set_gripper", counted_grip)
    ticks = 0
    original = system.loop.tick

    def tick():
        nonlocal ticks
        ticks += 1
        return original()

    monkeypatch.setattr(system.loop, "tick", tick)
    result = run_trial(system, 8.0)
    assert calls == {"step": ticks, "grip": ticks}
    assert np.all(system.follower.data.xfrc_applied == 0.0)
    assert result["success"], result


def test_unknown_strategy_and_task_are_refused():
    with pytest.raises(ValueError, match="valid: force, vision"):
        _system("lift", "telepathy")
    with pytest.raises(ValueError, match="no simulated operator"):
        behaviour_for(make_task("practice"), "force")


def test_views_hide_the_obstacle_and_show_nothing_in_the_dark():
    system = _system("box_dragging", "vision", seed=1, lights_on=False)
    model, vision = system.follower.model, system.operator.vision
    vision.observe(system.rig.cameras.snapshot())
    assert vision.sees("drag_block") and not vision.sees("drag_obstacle")
    assert vision.read_sensor("nothing shown") is None and vision.tcp() is not None
    true = system.task.block_position(model, system.follower.data) - system.follower.base
    model.light_active[:] = 0
    model.vis.headlight.active = 0
    vision.observe(system.rig.cameras.snapshot())
    assert not vision.lit and not vision.sees("drag_block") and vision.tcp() is None
    remembered = vision.look("drag_block")  # seen before the lights went out
    assert np.linalg.norm(remembered.position - true) < 0.03


FEEL_SEEDS = range(6)


@pytest.fixture(scope="module")
def felt_by_seed() -> dict[int, dict]:
    """Per seed: lift, feel, put back each block until the felt order is noted. What is
    tested is the operator's rule, so on a cue that carries weight: the paper's, on a plant
    without the joint friction the estimator does not model. (The observer cue's weight span
    is 0.1 N for 0.5 kg, README "Measuring the force cue", under the operator's Weber floor;
    and the plant's static friction also hides a light load from the paper's cue: 3 of 24
    settled pairs misordered with it here.)"""
    out = {}
    for seed in FEEL_SEEDS:
        system = _system("box_stacking", "force", seed=seed,
                         feedback=FeedbackConfig(mode="paper"), model_error=EXACT)
        _tick_until(system, lambda s=system: "felt_order" in s.operator.notes, 60.0)
        notes, task = system.operator.notes, system.task
        out[seed] = {"felt": notes["felt_weights_N"], "order": notes["felt_order"],
                     "true": dict(zip(task.blocks, 9.81 * task.masses, strict=True)),
                     "true_order": task.order(), "weber": system.operator.touch.weber,
                     "scale_uses": task.metrics()["scale_uses"]}
    return out


def test_force_strategy_settles_by_feel_what_feel_can_tell(felt_by_seed):
    """Lift, feel, put back, before any use of the balance. Weber noise makes the whole felt
    order a toss-up where two blocks weigh alike: over seeds 0-5 the persons of seeds 0, 1, 2
    and 4 get it wrong (the test once used seed 5 alone), all but one of their misordered
    pairs inside the doubt band, which the balance settles. So what must hold over persons:
    a pair felt apart by more than DOUBT_Z combined sds (settled by feel, never weighed) is
    rarely misordered (1 of 23 here: seed 0's block1/block3), and some persons feel the whole
    order right."""
    settled, wrong, right_orders = 0, [], []
    for seed, r in felt_by_seed.items():
        assert r["scale_uses"] == 0, seed
        sd = {b: r["weber"] * w + FELT_FLOOR_N for b, w in r["felt"].items()}
        for a, b in itertools.combinations(r["felt"], 2):
            wa, wb = r["felt"][a], r["felt"][b]
            if abs(wa - wb) > DOUBT_Z * float(np.hypot(sd[a], sd[b])):
                settled += 1
                if (wa > wb) != (r["true"][a] > r["true"][b]):
                    wrong.append((seed, a, b))
        if r["order"] == r["true_order"]:
            right_orders.append(seed)
    failing = sorted(set(felt_by_seed) - set(right_orders))
    assert settled >= 2 * len(felt_by_seed)  # feel does settle most pairs
    assert 10 * len(wrong) <= settled, (settled, wrong)  # at most one in ten misordered
    assert len(right_orders) >= 2, f"felt order wrong for seeds {failing}"


def test_without_touch_every_comparison_is_a_weighing():
    """The same rule numb: nothing is known, so the operator weighs the first pair it must
    compare (and the task counts it as one use)."""
    system = _system("box_stacking", "vision", feedback=FeedbackConfig(enabled=False), seed=1)
    _tick_until(system, lambda: system.task.metrics()["scale_uses"] >= 1, 60.0)
    assert "felt_weights_N" not in system.operator.notes  # it did not try to feel anything


def test_force_strategy_stops_dragging_before_the_line_in_the_dark():
    system = _system("box_dragging", "force", seed=1, lights_on=False)
    result = run_trial(system, 25.0)
    assert result["success"], result
    assert -0.05 <= result["stop_distance_m"] <= 0.002
    assert result["released"] and result["dark_since_s"] is not None
    assert result["operator"]["stopped_by"] == "touch"


def test_trials_are_reproducible():
    def once() -> dict:
        system = _system("box_dragging", "vision", feedback=FeedbackConfig(enabled=False), seed=2)
        result = run_trial(system, 25.0)
        del result["loop"]  # wall-clock figures
        return result

    assert once() == once()


@pytest.mark.parametrize("senses", SENSES)
def test_wipe_strategy_wipes_the_whole_path(senses):
    """Fingers together, one pass along the seen markers wipes them all. (Seed 2: with the
    fingers left open only one fingertip touched, 4 cm off the path, and five passes wiped
    64 %.)"""
    system = _system("wipe", senses, feedback=FeedbackConfig(enabled=senses == "force"), seed=2)
    result = run_trial(system, 30.0)
    assert result["success"], result
    assert result["wiped_fraction"] == 1.0
    assert system.operator.grip() == 1.0
