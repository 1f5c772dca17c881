"""How far a trial got when it failed, and why it ended: the failure cause of an episode.

`Progress` watches a trial while it runs (a teleoperated demonstration or a policy rollout):
whether a free object was ever held between two fingers, and whether it was held above the
task's lift height. The paper's Stack "partial success" ("the robot successfully picked up
the block but could not place it") is `lifted` without success. `failure_cause` turns what
was watched, how the episode ended and the task's own metrics into one short line, the same
for every task:

    never grasped an object · grasped, never lifted · lifted, not placed   (tasks with objects)
    wiped_fraction 0.63                        (tasks without: their *_fraction metrics)

A task that reports its own cause in `metrics()["failure"]` is believed instead.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import mujoco
import numpy as np

from acef.robots.scene import ROBOT_PREFIX
from acef.sim.contact import Contacts
from acef.sim.tasks.base import TaskBase

LIFT_M = 0.04  # above the table top, when the task names no lift height (robosuite's)
CHECK_PERIOD_S = 0.05


class Progress:
    """What a trial achieved short of success, checked every `CHECK_PERIOD_S` of sim time."""

    def __init__(self, task: TaskBase, model: mujoco.MjModel):
        self.task = task
        self.model = model
        self.lift_m = float(getattr(task, "lift_height", LIFT_M))
        index = task.index(model)
        self.objects = []  # (body id, geom mask) of each free object
        for j in range(model.njnt):
            body = int(model.jnt_bodyid[j])
            if (int(model.jnt_type[j]) == int(mujoco.mjtJoint.mjJNT_FREE)
                    and not model.body(body).name.startswith(ROBOT_PREFIX)):
                self.objects.append((body, index.geoms_of(body)))
        self.grasped = False
        self.lifted = False
        self._next = -np.inf

    def update(self, data: mujoco.MjData) -> None:
        """Call every physics step or tick; it looks only once per check period."""
        if not self.objects or data.time < self._next:
            return
        self._next = float(data.time) + CHECK_PERIOD_S - 1e-9
        index = self.task.index(self.model)
        contacts = Contacts.read(self.model, data)
        for body, geoms in self.objects:
            if index.grasped(contacts, geoms):
                self.grasped = True
                if data.xpos[body][2] > self.task.table_top + self.lift_m:
                    self.lifted = True

    def describe(self, metrics: Mapping[str, Any]) -> str:
        """How far the trial got (for a failed one)."""
        if self.objects:
            if self.lifted:
                return "lifted, not placed"
            return "grasped, never lifted" if self.grasped else "never grasped an object"
        fractions = [f"{k} {v:.2f}" for k, v in metrics.items()
                     if k.endswith("_fraction") and isinstance(v, int | float)]
        return ", ".join(fractions) or "task not achieved"


def failure_cause(success: bool, progress: Progress, metrics: Mapping[str, Any],
                  ending: str | None = None) -> str | None:
    """None for a success; else `"<ending>: <how far it got>"` (or the task's own cause).

    `ending` says how the episode stopped ("timed out", "operator stopped"); None when every
    failure ends the same way (a policy rollout reaching its horizon).
    """
    if success:
        return None
    own = metrics.get("failure")
    cause = str(own) if own else progress.describe(metrics)
    return f"{ending}: {cause}" if ending else cause
