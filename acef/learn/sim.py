"""The task instance a policy rollout runs on: seed `s` is the instance a recording of seed `s`
draws, because both come from `build_sim_teleop` (the one simulation builder)."""

from __future__ import annotations

import numpy as np

from acef.assembly.builder import RobotWaypoints, ScriptedPlan, build_sim_teleop
from acef.sim.follower import SimFollower
from acef.sim.tasks import TaskBase


def _rest(home: np.ndarray, table: float) -> RobotWaypoints:
    """A plan that never runs: a rollout drives the follower, not the simulated leader."""
    return [(0.1, home, "rest", 0.0)]


class Instance:
    """Task seed `seed` on robot `robot`: the follower (on the stored, portable model, as in a
    recording), its task, and the model's text."""

    def __init__(self, task: str, seed: int, robot: str = "panda"):
        system = build_sim_teleop(robot, ScriptedPlan(_rest), task, seed=seed, portable=True)
        assert system.task is not None and system.model_xml is not None
        self.seed = seed
        self.task: TaskBase = system.task
        self.follower: SimFollower = system.follower
        self.model_xml: str = system.model_xml
        self.spec = self.follower.spec
        self.model, self.data = self.follower.model, self.follower.data
