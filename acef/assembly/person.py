"""A person driving the simulated robot without the leader: keyboard or SpaceMouse.

`open_input` starts the device's reader, `build_input_sim` wires it to the robot's scene
(with a task's objects and conditions, e.g. the dragging task's lights off) through
`CartesianLoop`: the same IK and follower as the leader's path, the cue shown, not felt.
"""

from __future__ import annotations

import contextlib
from dataclasses import dataclass
from typing import Any

import numpy as np

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.ik.solver import AugmentedIK
from acef.inputs import INPUTS
from acef.robots.scene import TableLayout, build_scene
from acef.robots.spec import RobotSpec
from acef.sim.follower import SimFollower, substeps_for
from acef.sim.tasks import TaskBase, make_task
from acef.teleop.cartesian import CartesianLoop
from acef.teleop.clock import RateClock
from acef.teleop.session import SessionResult, drive
from acef.view import Status, open_view
from acef.view.web import LOOPBACK


def open_input(kind: str, spec: RobotSpec) -> Any:
    """The leader-less input `kind` ("keyboard", "spacemouse"), reading; `close()` it."""
    lower, upper = np.asarray(spec.workspace_min), np.asarray(spec.workspace_max)
    if kind == "keyboard":
        from acef.inputs.keyboard import KeyboardInput

        return KeyboardInput(lower, upper)
    if kind == "spacemouse":
        from acef.inputs.spacemouse import SpaceMouseInput, open_spacemouse

        return SpaceMouseInput(open_spacemouse(), lower, upper)
    raise InputError(f"unknown input '{kind}'; valid: {', '.join(INPUTS)}")


def controls_help(kind: str) -> str:
    from acef.inputs import keyboard, spacemouse

    return keyboard.HELP if kind == "keyboard" else spacemouse.HELP


@dataclass
class InputSim:
    loop: CartesianLoop
    follower: SimFollower
    task: TaskBase | None
    rng: np.random.Generator

    def reset(self) -> None:
        """The scene as at the start (a task draws its next instance), the target at home."""
        self.follower.reset()
        if self.task is not None:
            self.task.reset(self.follower.model, self.follower.data, self.rng)
        self.loop.reset(self.follower.spec.home)


def build_input_sim(spec: RobotSpec, source: Any, task: TaskBase | str | None = None,
                    feedback: FeedbackConfig | None = None, rate_hz: float = 500.0,
                    seed: int = 0, scene: Any = None) -> InputSim:
    """The robot's scene (and `task`'s) driven by `source` at `rate_hz`, paced in real time."""
    if isinstance(task, str):
        task = make_task(task)
    rng = np.random.default_rng(seed)
    layout = task.layout if task is not None else TableLayout()  # Wipe's table is higher
    if scene is None:
        scene = build_scene(spec, layout)
        if task is not None:
            task.build(scene, rng)
    follower = SimFollower(spec, layout, scene=scene,
                           substeps=substeps_for(rate_hz, layout.timestep))
    if task is not None:
        task.reset(follower.model, follower.data, rng)
    loop = CartesianLoop(source, follower, AugmentedIK(spec), feedback)
    loop.clock = RateClock(rate_hz, realtime=True)
    return InputSim(loop, follower, task, rng)


def run_input_teleop(spec: RobotSpec, kind: str, seconds: float | None, rate_hz: float,
                     feedback: FeedbackConfig | None, task: str | None = None,
                     task_options: dict | None = None, view: str = "auto",
                     view_host: str = LOOPBACK, view_port: int = 0) -> SessionResult:
    """`acef teleop --input keyboard|spacemouse`: until `seconds`, Ctrl-C or q."""
    task_obj = make_task(task, **(task_options or {})) if task else None
    with contextlib.ExitStack() as stack:
        source = open_input(kind, spec)
        stack.callback(source.close)
        sim = build_input_sim(spec, source, task_obj, feedback, rate_hz)
        live = open_view(view, sim.loop, sim.follower, person=True, host=view_host,
                         port=view_port, status=Status(
                             mode=f"acef teleop: {spec.name} from the {kind} (no haptics)",
                             task=getattr(task_obj, "instructions", ""),
                             controls=controls_help(kind)))
        if live is not None:
            stack.callback(live.close)
        sim.loop.clock.start()
        result = drive(sim.loop, seconds, live.publish if live is not None else None)
        target = sim.loop.source.command(0.0).position
        tcp = sim.follower.tcp_position()
        print(f"final target {np.round(target, 4).tolist()} m, follower TCP "
              f"{np.round(tcp, 4).tolist()} m", flush=True)
        return result
