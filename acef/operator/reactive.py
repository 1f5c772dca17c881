"""A reactive simulated operator: a behaviour decides, a hand on the leader's handle acts.

The behaviour is a generator (a task's state machine) advanced every `decision_period` s of
simulated time; it sees the scene through `Vision` (camera snapshots handed over by the
simulation just before each decision: `view_due`, `observe`) and the handle through `Touch`,
and acts only as a person at the leader can: it moves the hand target (minimum-jerk reaches
aimed at robot-frame goals through the inverse workspace map, as a scripted operator's),
turns the wrist (read by the IMU on ACE-F; on a joint-copy leader the hand turns the handle)
and squeezes the trigger. The hand holds the handle through its grip impedance, so what the
leader renders both moves the handle and is felt.

The operator knows the device it holds only as a person does: where its hand must go for a
robot-frame goal (the workspace map), whether the device can get there (`reach`), and, on
ACE-F, a clutch to reposition the hand on the small leader. A joint-copy leader has no clutch
and reaches wherever the robot does.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator

import numpy as np

from acef.leader.arm import LeaderArm
from acef.operator.hand import Hand
from acef.operator.perception import Touch, View, Vision
from acef.operator.script import min_jerk
from acef.retarget.workspace import Clutch, WorkspaceMap

REACH_TOLERANCE = 0.002  # leader tip error (m) above which a point is out of the arm's reach

Behaviour = Callable[["ReactiveOperator"], Iterator[None]]
Reach = Callable[[np.ndarray], bool]  # whether the device can put its handle at a leader point


def arm_reach(arm: LeaderArm) -> Reach:
    """The ACE-F leader's reach: its tip gets to the point within `REACH_TOLERANCE`."""
    def reach(tip: np.ndarray) -> bool:
        return float(np.linalg.norm(arm.fk(arm.pose_for_tip(tip)) - tip)) < REACH_TOLERANCE
    return reach


def anywhere(tip: np.ndarray) -> bool:
    """A joint-copy leader's reach: the robot's own (scaled), so no clutching."""
    return True


class _Move:
    """A minimum-jerk move of the hand target (leader frame) and the wrist yaw."""

    def __init__(self, start: np.ndarray, end: np.ndarray, yaw0: float, yaw1: float,
                 duration: float, linear: bool = False):
        self.start, self.end = start.copy(), end.copy()
        self.yaw0, self.yaw1 = yaw0, yaw1
        self.duration = duration
        self.linear = linear
        self.t = 0.0

    def advance(self, dt: float) -> tuple[np.ndarray, np.ndarray, float, bool]:
        self.t += dt
        if self.linear:
            s, ds = min(self.t / self.duration, 1.0), 1.0
        else:
            s, ds = min_jerk(self.t / self.duration)
        delta = self.end - self.start
        done = self.t >= self.duration
        velocity = np.zeros(3) if done else ds * delta / self.duration
        return self.start + s * delta, velocity, self.yaw0 + s * (self.yaw1 - self.yaw0), done


class ReactiveOperator:
    """An operator that decides as it goes (see `ScriptedOperator` for the face it shares)."""

    duration = None  # no fixed script: it is done when its behaviour ends

    def __init__(
        self,
        hand: Hand,
        workspace: WorkspaceMap,
        reach: Reach,
        start_tip: np.ndarray,
        vision: Vision,
        touch: Touch,
        behaviour: Behaviour,
        rng: np.random.Generator,
        clutch: Clutch | None = None,
        decision_period: float = 0.01,
    ):
        self.hand = hand
        self.workspace = workspace
        self.reach_of = reach
        self.clutch = clutch
        self.home_tip = np.asarray(start_tip, dtype=float).copy()
        self.tip = self.home_tip.copy()
        self.vision = vision
        self.touch = touch
        self.rng = rng
        self.decision_period = decision_period
        self.position = np.asarray(start_tip, dtype=float).copy()
        self.velocity = np.zeros(3)
        self.yaw = 0.0
        self.trigger = 0.0
        self.label = "start"
        self.time = 0.0
        self.done = False
        self.notes: dict[str, object] = {}
        self._move: _Move | None = None
        self._next_decision = 0.0
        self._plan = behaviour(self)

    # --- what the rig calls -------------------------------------------------------------------

    def view_due(self, dt: float) -> bool:
        """Whether the next physics step of `dt` brings a decision (so a fresh view is due)."""
        return not self.done and self.time + dt >= self._next_decision

    def observe(self, view: View) -> None:
        """What the cameras show now, handed over by the simulation."""
        self.vision.observe(view)

    def force(self, tip: np.ndarray, tip_velocity: np.ndarray, dt: float) -> np.ndarray:
        """One physics step: feel, decide when due, move the hand; the force on the handle."""
        self.time += dt
        self.tip = tip
        self.touch.sense(self.hand.felt_force, dt)
        if not self.done and self.time >= self._next_decision:
            self._next_decision += self.decision_period
            try:
                next(self._plan)
            except StopIteration:
                self.done = True
        if self._move is not None:
            self.position, self.velocity, self.yaw, finished = self._move.advance(dt)
            if finished:
                self._move = None
        else:
            self.velocity = np.zeros(3)
        return self.hand.force_on_handle(self.position, self.velocity, tip, tip_velocity)

    def grip(self) -> float:
        return self.trigger

    def orientation(self) -> np.ndarray:
        """The wrist's true orientation (wxyz): a yaw about vertical, read by the IMU."""
        return np.array([np.cos(self.yaw / 2), 0.0, 0.0, np.sin(self.yaw / 2)])

    # --- what behaviours use ------------------------------------------------------------------

    def to_leader(self, robot_point: np.ndarray) -> np.ndarray:
        """Where the hand must go for the robot target to be `robot_point` (inverse map)."""
        ws = self.workspace
        return ws.rotation.T @ (np.asarray(robot_point) - ws.offset) / ws.scale

    def aim(self) -> np.ndarray:
        """The robot-frame point the hand currently aims at."""
        return self.workspace.to_robot(self.position)

    def moving(self) -> bool:
        return self._move is not None

    def reach(self, goal: np.ndarray, speed: float, yaw: float | None = None,
              min_duration: float = 0.3, linear: bool = False) -> None:
        """Start a minimum-jerk reach (or, `linear`, a constant-speed glide, as when feeling
        one's way) to robot-frame `goal` at mean `speed` (robot m/s)."""
        end = self.to_leader(goal)
        yaw1 = self.yaw if yaw is None else yaw
        distance = float(np.linalg.norm(goal - self.aim()))
        duration = max(distance / speed, abs(yaw1 - self.yaw) / 1.5, min_duration)
        self._move = _Move(self.position, end, self.yaw, yaw1, duration, linear)

    def steer(self, goal: np.ndarray) -> None:
        """Glide the hand at constant speed to robot-frame `goal` over one decision period:
        continuous guidance (a stroke, a pressure correction) decided step by step."""
        self._move = _Move(self.position, self.to_leader(goal), self.yaw, self.yaw,
                           self.decision_period, linear=True)

    def stop(self) -> None:
        """Hold the hand where it is."""
        self._move = None

    def reachable(self, robot_point: np.ndarray) -> bool:
        """Whether the leader's tip can get to where `robot_point` maps (the arm's reach)."""
        return self.reach_of(self.to_leader(robot_point))

    def reposition(self, goal: np.ndarray, speed: float) -> Iterator[None]:
        """Clutch: the robot holds while the hand moves back, so that the way to `goal` is
        centred on the leader's home, then re-engage (as a person on a small leader does)."""
        if self.clutch is None:
            raise RuntimeError("this device has no clutch: it should reach every goal")
        self.label = "clutch"
        needed = self.workspace.vector_to_leader(goal - self.aim())
        self.clutch.disengage(self.tip)
        back = self.home_tip - needed / 2
        self._move = _Move(self.position, back, self.yaw, self.yaw,
                           max(float(np.linalg.norm(back - self.position)) * 1.5 / speed, 0.3))
        while self.moving():
            yield
        yield from self.wait(0.2)
        self.clutch.engage(self.tip)

    def go(self, goal: np.ndarray, speed: float, yaw: float | None = None,
           label: str | None = None) -> Iterator[None]:
        """Reach `goal` (clutching first if it is out of reach) and wait until there."""
        if not self.reachable(goal):
            yield from self.reposition(goal, speed)
        if label is not None:
            self.label = label
        self.reach(goal, speed, yaw)
        while self.moving():
            yield

    def wait(self, seconds: float) -> Iterator[None]:
        for _ in range(max(1, round(seconds / self.decision_period))):
            yield

    def squeeze(self, trigger: float, seconds: float = 0.4) -> Iterator[None]:
        """Set the trigger and give the gripper time to act."""
        self.trigger = trigger
        yield from self.wait(seconds)
