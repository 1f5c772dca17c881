"""Motor skills of the simulated operator, shared by the task strategies.

Each skill is a generator over decision steps of a `ReactiveOperator` (use `yield from`);
goals are in the robot's base frame. Two ways to find a surface: `feel_down` descends slowly
until the felt force rises (the force cue: the follower stopped by contact lags its target,
and the leader renders that lag), `look_down` goes to a visually estimated height and
hesitates there, as a person without the cue does before committing.
"""

from __future__ import annotations

import itertools
from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from acef.operator.reactive import ReactiveOperator

UP = np.array([0.0, 0.0, 1.0])
FEEL_WARMUP_S = 0.5  # start of a feeling descent, whose felt force serves as the baseline
CONTACT_CONFIRM = 3  # decisions in a row above the rise before a touch is believed
CAREFUL_ZONE = 0.025  # m above a seen target where a sight-only operator slows down


@dataclass(frozen=True)
class Style:
    """How one person moves and reacts (robot-frame m/s, s, N felt at the handle)."""

    speed: float = 0.3  # free-space reaches
    careful: float = 0.05  # last few centimetres by sight
    feel_speed: float = 0.05  # descending while feeling for contact
    hover: float = 0.05  # clearance kept above objects when moving over them
    haptic_reaction: float = 0.15  # from a felt change to acting on it
    visual_reaction: float = 0.3  # from a seen change to acting on it
    contact_rise: float = 0.3  # felt force rise read as "touching"
    back_off: float = 0.008  # rise after feeling the table, before closing the gripper
    hesitation: float = 0.4  # pause before committing on sight alone


def draw_style(rng: np.random.Generator) -> Style:
    """A person: speeds within ±15 %, reactions within ±20 % of the nominal ones."""
    base = Style()
    fast, react = rng.uniform(0.85, 1.15), rng.uniform(0.8, 1.2)
    return Style(
        speed=base.speed * fast, careful=base.careful * fast, feel_speed=base.feel_speed * fast,
        hover=base.hover, haptic_reaction=base.haptic_reaction * react,
        visual_reaction=base.visual_reaction * react, contact_rise=base.contact_rise,
        back_off=base.back_off, hesitation=base.hesitation * float(rng.uniform(0.7, 1.3)),
    )


def travel(op: ReactiveOperator, st: Style, goal: np.ndarray, yaw: float | None = None,
           label: str = "approach") -> Iterator[None]:
    """To `goal` over whatever stands between: up (or on) at the higher of the two heights,
    across, then down, as a person moves over a tower rather than through it."""
    aim = op.aim()
    height = max(float(aim[2]), float(goal[2]))
    if float(np.linalg.norm(goal[:2] - aim[:2])) > 0.02:
        if height > aim[2] + 0.005:
            yield from op.go(np.r_[aim[:2], height], st.speed, label=label)
        yield from op.go(np.r_[goal[:2], height], st.speed, yaw=yaw, label=label)
    yield from op.go(goal, st.speed, yaw=yaw, label=label)


def settle_felt(op: ReactiveOperator, seconds: float = 0.3) -> Iterator[None]:
    """Hold still and return the mean felt force over the second half of `seconds`."""
    op.stop()
    yield from op.wait(seconds / 2)
    samples = []
    for _ in op.wait(seconds / 2):
        samples.append(op.touch.felt.copy())
        yield
    return np.mean(samples, axis=0)


def feel_down(op: ReactiveOperator, st: Style, floor_z: float) -> Iterator[None]:
    """Descend until the felt upward force rises by `contact_rise`; returns the aimed height
    where contact was felt (None if the floor was reached without feeling anything)."""
    yield from settle_felt(op, 0.2)
    goal = op.aim()
    goal[2] = floor_z
    op.label = "feel"
    op.reach(goal, st.feel_speed, linear=True)
    # the glide's start jolts the handle: what steady descent feels like is learnt after it
    samples = []
    for _ in op.wait(FEEL_WARMUP_S):
        yield
        samples.append(float(op.touch.felt[2]))
    baseline = float(np.mean(samples[-10:]))
    above = 0
    while op.moving():
        yield
        above = above + 1 if op.touch.felt[2] - baseline > st.contact_rise else 0
        if above >= CONTACT_CONFIRM:
            contact = float(op.aim()[2])
            yield from op.wait(st.haptic_reaction)
            op.stop()
            return contact
    return None


def look_down(op: ReactiveOperator, st: Style, z: float) -> Iterator[None]:
    """Down to a seen height: quickly to `CAREFUL_ZONE` above, carefully the rest (depth by
    sight is uncertain to about a centimetre), then hesitate."""
    goal = op.aim()
    if goal[2] > z + CAREFUL_ZONE:
        goal[2] = z + CAREFUL_ZONE
        yield from op.go(goal, st.speed, label="descend")
    goal[2] = z
    yield from op.go(goal, st.careful, label="descend")
    yield from op.wait(st.hesitation)


def grasp(op: ReactiveOperator, st: Style, use_touch: bool, body: str, table_z: float,
          top: float, attempts: int = 3) -> Iterator[None]:
    """Pick `body` (its top `top` above its centre) and lift it; returns whether it came up.

    With touch: feel the fingertips meet the surface below, back off, close. By sight: go to
    the seen centre height and close there. Either way the operator watches the object as it
    lifts and tries again (by sight a little lower) if it stayed behind.
    """
    lower = 0.0
    for _ in range(attempts):
        sighting = op.vision.look(body)
        if sighting is None:
            return False
        centre, yaw = sighting.position, square_yaw(sighting.yaw)
        above = centre + UP * (top + st.hover)
        yield from travel(op, st, above, yaw)
        if use_touch:
            contact = yield from feel_down(op, st, table_z - 0.03)
            if contact is not None:
                yield from op.go(np.r_[centre[:2], contact + st.back_off], st.careful,
                                 label="back off")
        else:
            yield from look_down(op, st, float(centre[2]) - lower)
        op.label = "close"
        yield from op.squeeze(1.0, 0.4)
        yield from op.go(above, st.careful * 2, label="lift")
        after = op.vision.look(body)
        if after is None or after.position[2] - centre[2] > 0.5 * st.hover:
            return True
        op.label = "missed"
        yield from op.squeeze(0.0, 0.3)
        lower += 0.006
    return False


def release(op: ReactiveOperator, st: Style, use_touch: bool, centre: np.ndarray,
            half: float) -> Iterator[None]:
    """Set the held object down with its centre at the seen `centre`, let go and rise."""
    above = centre + UP * (half + st.hover)
    yield from travel(op, st, above, label="carry")
    if use_touch:
        yield from feel_down(op, st, float(centre[2]) - 0.03)
    else:
        yield from look_down(op, st, float(centre[2]) + 0.003)
    op.label = "release"
    yield from op.squeeze(0.0, 0.3)
    yield from op.go(above, st.careful * 2, label="rise")


def square_yaw(yaw: float) -> float:
    """A square object's yaw folded into ±45° (a grasp works every 90°)."""
    return float((yaw + np.pi / 4) % (np.pi / 2) - np.pi / 4)


PRESS_FELT_N = 1.0  # the pressure a force-cued operator keeps while mopping or wiping (felt)
PRESS_GAIN = 0.01  # its pressure correction, robot m/s per N of felt error
VISUAL_GAIN = 1.0  # 1/s: how fast a seen drift of the tool off the path is corrected
STROKE_SPEED = 0.12  # mopping and wiping speed along the line (robot m/s)


def press_along(op: ReactiveOperator, st: Style, use_touch: bool, points: np.ndarray,
                depth_z: float) -> Iterator[None]:
    """Touch down at the first point and slide through the rest at `STROKE_SPEED`.

    With touch, the height follows the felt pressure (a slow correction towards
    `PRESS_FELT_N`); by sight it stays at `depth_z`. Either way the person corrects what it
    sees of the tool drifting off the path.
    """
    start = points[0]
    yield from op.go(np.r_[start[:2], depth_z + 0.03], st.speed, label="approach")
    if use_touch:
        contact = yield from feel_down(op, st, depth_z - 0.03)
        z = float(op.aim()[2]) if contact is not None else depth_z
    else:
        yield from op.go(np.r_[start[:2], depth_z], st.careful, label="press")
        z = depth_z
    op.label = "stroke"
    dt = op.decision_period
    correction = np.zeros(2)
    for a, b in itertools.pairwise(points):
        length = float(np.linalg.norm(b[:2] - a[:2]))
        steps = max(1, round(length / (STROKE_SPEED * dt)))
        for k in range(1, steps + 1):
            if use_touch:
                error = PRESS_FELT_N - float(op.touch.felt[2])
                z -= float(np.clip(PRESS_GAIN * error, -0.05, 0.05)) * dt
            point = a[:2] + (b[:2] - a[:2]) * k / steps
            tool = op.vision.tcp()
            if tool is not None:
                correction += VISUAL_GAIN * dt * (point - tool[:2])
            op.steer(np.r_[point + correction, z])
            yield
    yield from op.go(op.aim() + UP * 0.05, st.speed, label="lift")
