"""A scripted run's per-tick signals, logged in the robot frame for scoring and plotting."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from acef.assembly.builder import SimTeleop
from acef.teleop.loop import Tick

CONTACT_WINDOW_S = 0.02  # the true force is read as a 50 Hz force sensor would


@dataclass
class RunLog:
    """Per-tick signals of a run, in the robot frame (forces in N, positions in m)."""

    time: np.ndarray
    label: np.ndarray
    rendered_force: np.ndarray
    felt_force: np.ndarray
    contact_force: np.ndarray
    factor: np.ndarray
    delta_ee: np.ndarray
    tip: np.ndarray
    ee: np.ndarray
    leader_torque: np.ndarray
    tick_s: np.ndarray
    q_target: np.ndarray  # the follower's joint targets and joint angles, (N, dof)
    q: np.ndarray
    contact_estimate: np.ndarray  # the follower's own estimate of `contact_force` (N, 3)

    def __len__(self) -> int:
        return len(self.time)

    def sensed_contact(self, fs: float) -> np.ndarray:
        """The true contact force as a 50 Hz force sensor reads it: each sample the average
        of the last 20 ms up to and including it (causal, so the reference never knows a
        contact before it happens)."""
        return smoothed(self.contact_force, max(1, round(CONTACT_WINDOW_S * fs)))


def smoothed(signal: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average along time (the first axis): sample k averages samples
    k−window+1 … k; the first window−1 samples average the ones that exist so far."""
    if window <= 1:
        return signal
    x = np.asarray(signal, dtype=float)
    padded = np.concatenate([np.zeros((window - 1,) + x.shape[1:]), x])
    total = sliding_window_view(padded, window, axis=0).sum(axis=-1)
    count = np.minimum(np.arange(1, len(x) + 1), window).reshape((-1,) + (1,) * (x.ndim - 1))
    return total / count


def run_scenario(system: SimTeleop, seconds: float,
                 on_tick: Callable[[Tick], None] | None = None) -> tuple[RunLog, float]:
    """Tick the loop for `seconds` of simulated time; returns the log and the wall time.
    `on_tick` (e.g. a live view's `publish`) sees every tick."""
    loop, rig = system.loop, system.rig
    n = round(seconds / loop.dt)
    cols = {name: np.zeros((n, 3)) for name in (
        "rendered", "felt", "contact", "delta", "tip", "ee", "torque", "estimate")}
    factor, stamps, work, labels = np.zeros(n), np.zeros(n), np.zeros(n), []
    dof = system.follower.q.size
    q_target, q = np.zeros((n, dof)), np.zeros((n, dof))
    start = time.perf_counter()
    for i in range(n):
        tick = loop.tick()
        if on_tick is not None:
            on_tick(tick)
        stamps[i] = tick.time
        cols["rendered"][i] = system.workspace.direction_to_robot(tick.feedback.force)
        cols["felt"][i] = system.workspace.direction_to_robot(system.operator.hand.felt_force)
        cols["contact"][i] = system.contact.on_robot(system.follower.data)
        cols["estimate"][i] = system.follower.contact_force()
        cols["delta"][i] = tick.feedback.delta_ee
        cols["tip"][i] = tick.tip
        cols["ee"][i] = tick.ee
        cols["torque"][i] = tick.leader_torque
        q_target[i] = tick.q_target
        q[i] = system.follower.q
        factor[i] = tick.feedback.factor
        work[i] = tick.work_s
        labels.append(rig.label)
    wall = time.perf_counter() - start
    log = RunLog(
        stamps, np.array(labels), cols["rendered"], cols["felt"], cols["contact"], factor,
        cols["delta"], cols["tip"], cols["ee"], cols["torque"], work, q_target, q,
        cols["estimate"],
    )
    return log, wall
