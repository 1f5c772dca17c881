"""Recording a person without the leader: keyboard or SpaceMouse, episodes at their command.

The person starts an episode (Enter, or the SpaceMouse's right button), performs it, and
saves it as a success (y / a tap) or a failure (n / a 1 s hold), or discards it (x / both
buttons) to record it again; q or Ctrl-C ends the session. Each start puts the scene back
(the robot home, a task's next instance drawn). A discarded episode leaves no trace in the
dataset; a saved one is committed as every episode is (`Recorder`). The view shows the
controls, the recording state and the count of saved episodes.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Any

import mujoco
import numpy as np

from acef.assembly.person import build_input_sim, controls_help, open_input
from acef.feedback.spring import FeedbackConfig
from acef.record.recorder import SIM_CAMERAS, Recorder
from acef.record.session import (
    LatchedImu,
    RecordingSession,
    SimFrames,
    run_with_signals,
    sim_env_args,
    sim_features,
)
from acef.robots.registry import get_spec
from acef.robots.scene import TableLayout, build_scene, portable_scene_xml
from acef.sim.tasks import make_task
from acef.teleop.session import FixedOrientation
from acef.view import Status, open_view
from acef.view.web import LOOPBACK

EPISODE_HELP = {
    "keyboard": "episodes: Enter start · y save success · n save failure · x discard · q quit",
    "spacemouse": "episodes: right button tap start / save success, hold 1 s save failure, "
                  "both buttons discard; q or Ctrl-C in the terminal quits",
}


class ViewedEpisodes:
    """Keeps the view's recording state and message in step with the episode events."""

    def __init__(self, live: Any, echo: Any):
        self.live, self.echo, self.saved = live, echo, 0

    def __call__(self, name: str, value: Any) -> None:
        messages = {
            "begin": f"episode {value}: recording",
            "end": f"episode {value}: saved as a success",
            "failure": f"episode {value}: saved as a failure",
            "discard": f"episode {value}: discarded (nothing kept); start again when ready",
        }
        if name in ("end", "failure"):
            self.saved += 1
        if name in messages:
            self.echo(messages[name])
            if self.live is not None:
                self.live.recording = name == "begin"
                self.live.episodes = self.saved
                self.live.set_status(message=messages[name])


def record_person(
    robot: str,
    kind: str,
    out_dir: str | Path,
    task: str | None = None,
    task_options: dict | None = None,
    feedback: bool = True,
    velocity_term: str = "v2",
    rate_hz: float = 20.0,
    image_size: tuple[int, int] = (128, 128),
    loop_hz: float = 500.0,
    seed: int = 0,
    view: str = "auto",
    view_host: str = LOOPBACK,
    view_port: int = 0,
    cameras: dict[str, str] = SIM_CAMERAS,
    max_ticks: int | None = None,
    cue: str = FeedbackConfig.mode,
) -> list[Any]:
    """Record episodes of a person on `kind` ("keyboard", "spacemouse") in the simulation
    (`cue`: the cue mode, stored with each episode)."""
    spec = get_spec(robot)
    config = FeedbackConfig(enabled=feedback, mode=cue, velocity_term=velocity_term)
    task_obj = make_task(task, **(task_options or {})) if task else None
    layout = task_obj.layout if task_obj is not None else TableLayout()  # Wipe's is higher
    scene = build_scene(spec, layout)
    if task_obj is not None:
        task_obj.build(scene, np.random.default_rng(seed))
    xml = portable_scene_xml(spec, scene)
    with contextlib.ExitStack() as stack:
        source = open_input(kind, spec)
        stack.callback(source.close)
        sim = build_input_sim(spec, source, task_obj, config, loop_hz, seed,
                              scene=mujoco.MjSpec.from_string(xml))
        loop, follower = sim.loop, sim.follower
        imu = LatchedImu(FixedOrientation())
        features = sim_features(follower, cameras, image_size)
        env_args = sim_env_args(spec, task or "teleop", rate_hz, image_size, cameras, loop.dt)
        recorder = Recorder(out_dir, xml, features, env_args, cameras=cameras, on_full="drop")
        session = RecordingSession(loop, SimFrames(follower, imu, loop.cue), recorder,
                                   rate_hz)
        live = open_view(view, loop, follower, person=True, host=view_host, port=view_port,
                         status=Status(mode=f"acef record: {spec.name} from the {kind} "
                                            "(no haptics)",
                                       task=getattr(task_obj, "instructions", ""),
                                       controls=f"{controls_help(kind)}\n{EPISODE_HELP[kind]}",
                                       message="press start to record an episode"))
        if live is not None:
            stack.callback(live.close)
        echo = getattr(source, "echo", print)
        echo(EPISODE_HELP[kind])
        attrs = {"robot": spec.name, "task": task or "teleop", "feedback": feedback,
                 "velocity_term": velocity_term, "input": kind}
        loop.clock.start()
        return run_with_signals(
            session, lambda k: {**attrs, "seed": seed + k}, ViewedEpisodes(live, echo),
            max_ticks, controls=[source.events], on_tick=live and live.publish,
            before_begin=sim.reset)
