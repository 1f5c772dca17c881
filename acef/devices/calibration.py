"""Leader-arm calibration: a guided procedure, a file that survives power cycles, and the maths.

Model: a motor reports its raw angle ``p`` (Present Position, rad, multi-turn) and
``p = direction·q + offset + 2π·k`` for its joint angle ``q`` and an unknown whole number of
turns ``k``: the XM430 forgets its turn count when powered off (it powers up within one turn),
and a motor swapped or re-horned can land anywhere. So the file stores ``offset`` modulo 2π only,
and each session resolves ``k`` once at start-up: the ``k`` that puts ``q`` into the window
``[c − π, c + π)`` around the centre ``c`` of the joint's limits. Any joint range narrower than
2π (required when loading) lies inside that window, so a motor that powers up ±4096·k counts
away maps to the same joint angle. Within a session ``k`` stays fixed, since the multi-turn count
is continuous while powered.

File (JSON, default ``~/.config/acef/leader_calibration.json``, or ``$XDG_CONFIG_HOME``)::

    {"version": 1, "leader_spec": "acef_leader_3dof", "created": "2025-…+00:00",
     "ids": [1, 2, 3], "model_numbers": [1020, 1020, 1020], "baud": 4000000,
     "offsets_rad": [...], "directions": [1, -1, 1], "calibration_pose": [0, 0, 0]}
"""

from __future__ import annotations

import datetime
import json
import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from acef.devices.commands import calibrate_command, doctor_command
from acef.devices.dynamixel.bus import BusFault, DynamixelBus
from acef.devices.dynamixel.control_table import MODEL_NUMBER
from acef.errors import DeviceError
from acef.leader.spec import LeaderSpec, load_leader_spec

FILE_VERSION = 1
TWO_PI = 2.0 * math.pi
MIN_MOVE_RAD = 0.2  # ≈ 11°: smaller moves are rejected, they cannot be told from a bump
MOVE_ATTEMPTS = 3
_READ_TRIES = 3
_LATE_REPLY_S = 0.02

POSE_DESCRIPTION = (
    "base facing forward (+x), upper arm vertical, forearm horizontal pointing forward"
)
POSITIVE_MOTION = (
    "yaw the base counter-clockwise seen from above (turn the arm to its left)",
    "lean the upper arm forward (away from the base)",
    "fold the forearm down (tip towards the table)",
)


class CalibrationError(DeviceError):
    """A calibration could not be made, loaded, or does not fit the arm; the message says how."""


class CalibrationMissingError(CalibrationError, FileNotFoundError):
    """No calibration file: the leader must not start on guessed offsets."""


class CalibrationMismatchError(CalibrationError):
    """The arm reads a pose the calibration says is impossible (wrong file, slipped horn)."""



def default_calibration_path() -> Path:
    """``$XDG_CONFIG_HOME/acef/leader_calibration.json`` (``~/.config`` by default)."""
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(Path.home(), ".config")
    return Path(base) / "acef" / "leader_calibration.json"


@dataclass(frozen=True)
class LeaderCalibration:
    """Per joint (in motor ID order): ID, offset mod 2π (rad) and direction (±1)."""

    ids: tuple[int, ...]
    offsets: tuple[float, ...]
    directions: tuple[int, ...]
    leader_spec: str
    model_numbers: tuple[int, ...]
    baud: int
    created: str = ""
    calibration_pose: tuple[float, ...] = (0.0, 0.0, 0.0)

    def turns(self, raw: ArrayLike, lower: ArrayLike, upper: ArrayLike) -> NDArray[np.int64]:
        """Whole turns k per motor that bring q into the window around each joint's range."""
        q0 = self._unwrapped(raw)
        centre = (np.asarray(lower, dtype=float) + np.asarray(upper, dtype=float)) / 2.0
        return np.floor((q0 - centre + math.pi) / TWO_PI).astype(np.int64)

    def joint_positions(self, raw: ArrayLike, turns: ArrayLike) -> NDArray[np.float64]:
        """Joint angles (rad) from raw motor angles and the turns resolved at start-up."""
        return self._unwrapped(raw) - TWO_PI * np.asarray(turns, dtype=float)

    def joint_velocities(self, raw_velocity: ArrayLike) -> NDArray[np.float64]:
        return np.asarray(self.directions, dtype=float) * np.asarray(raw_velocity, dtype=float)

    def motor_values(self, joint_values: ArrayLike) -> NDArray[np.float64]:
        """Joint-side torques or currents to motor side (the direction flips their sign)."""
        return np.asarray(self.directions, dtype=float) * np.asarray(joint_values, dtype=float)

    def _unwrapped(self, raw: ArrayLike) -> NDArray[np.float64]:
        d = np.asarray(self.directions, dtype=float)
        return d * (np.asarray(raw, dtype=float) - np.asarray(self.offsets, dtype=float))

    def to_dict(self) -> dict[str, Any]:
        return {
            "version": FILE_VERSION,
            "leader_spec": self.leader_spec,
            "created": self.created,
            "ids": list(self.ids),
            "model_numbers": list(self.model_numbers),
            "baud": self.baud,
            "offsets_rad": list(self.offsets),
            "directions": list(self.directions),
            "calibration_pose": list(self.calibration_pose),
        }

    def save(self, path: str | Path | None = None) -> Path:
        """Write the JSON file (parent folders created); written whole, then renamed."""
        target = Path(path) if path is not None else default_calibration_path()
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.name + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2) + "\n", "utf-8")
        tmp.replace(target)
        return target

    @classmethod
    def from_dict(cls, data: Any, source: str = "") -> LeaderCalibration:
        """Validate parsed JSON; errors name the file and the field."""
        where = f"{source}: " if source else ""

        def bad(field: str, why: str) -> CalibrationError:
            return CalibrationError(
                f"{where}invalid calibration field '{field}' ({why}); re-run calibration: "
                f"`{calibrate_command()}`"
            )

        if not isinstance(data, dict):
            raise bad("<root>", "must be a JSON object")
        if data.get("version") != FILE_VERSION:
            raise bad("version", f"expected {FILE_VERSION}, got {data.get('version')!r}")

        def numbers(field: str, kind: type, n: int | None) -> tuple[Any, ...]:
            value = data.get(field)
            if not isinstance(value, list) or (n is not None and len(value) != n):
                raise bad(field, f"must be a list of {n or 'some'} numbers, got {value!r}")
            for v in value:
                if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                    raise bad(field, f"must hold finite numbers, got {v!r}")
                if kind is int and v != int(v):
                    raise bad(field, f"must hold integers, got {v!r}")
            return tuple(kind(v) for v in value)

        ids = numbers("ids", int, None)
        n = len(ids)
        if n == 0 or len(set(ids)) != n or not all(0 <= i <= 252 for i in ids):
            raise bad("ids", f"must be distinct motor IDs 0..252, got {list(ids)}")
        offsets = numbers("offsets_rad", float, n)
        if not all(0.0 <= o < TWO_PI for o in offsets):
            raise bad("offsets_rad", "must lie in [0, 2π)")
        directions = numbers("directions", int, n)
        if not all(d in (-1, 1) for d in directions):
            raise bad("directions", f"must be +1 or -1, got {list(directions)}")
        spec = data.get("leader_spec")
        if not isinstance(spec, str) or not spec:
            raise bad("leader_spec", "must name the leader spec")
        baud = data.get("baud")
        if not isinstance(baud, int) or isinstance(baud, bool) or baud <= 0:
            raise bad("baud", f"must be a positive integer, got {baud!r}")
        return cls(
            ids=ids,
            offsets=offsets,
            directions=directions,
            leader_spec=spec,
            model_numbers=numbers("model_numbers", int, n),
            baud=baud,
            created=str(data.get("created", "")),
            calibration_pose=numbers("calibration_pose", float, n),
        )

    def check_spec(self, spec: LeaderSpec) -> None:
        """Refuse a calibration of another arm, or joint ranges the turn resolution can't take."""
        if self.leader_spec != spec.name:
            raise CalibrationMismatchError(
                f"the calibration is for leader spec '{self.leader_spec}' but the arm in use is "
                f"'{spec.name}'; re-run calibration: `{calibrate_command()}`"
            )
        check_spec_fits(spec, len(self.ids))


def check_spec_fits(spec: LeaderSpec, motors: int) -> None:
    """One motor per joint, and each joint range under a turn (else k is ambiguous)."""
    if motors != len(spec.joints.lower):
        raise CalibrationMismatchError(
            f"{motors} motors but the leader spec '{spec.name}' has {len(spec.joints.lower)} "
            f"joints; re-run calibration: `{calibrate_command()}`"
        )
    for j, (lo, hi) in enumerate(zip(spec.joints.lower, spec.joints.upper, strict=True)):
        if hi - lo >= TWO_PI:
            raise CalibrationError(
                f"joint {j} range [{lo}, {hi}] spans a full turn or more: its turn count "
                "cannot be recovered after a power cycle; narrow the limits in the spec"
            )


def load_calibration(path: str | Path | None = None, port: str | None = None) -> LeaderCalibration:
    """Read and validate a calibration; a missing file says which command creates it."""
    source = Path(path) if path is not None else default_calibration_path()
    try:
        text = source.read_text("utf-8")
    except FileNotFoundError:
        raise CalibrationMissingError(
            f"no leader calibration at {source}; the leader arm will not start uncalibrated. "
            f"Create it with: `{calibrate_command(port)}`"
        ) from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CalibrationError(
            f"{source}: not valid JSON ({exc}); re-run calibration: `{calibrate_command(port)}`"
        ) from None
    return LeaderCalibration.from_dict(data, str(source))


def read_positions(bus: DynamixelBus) -> NDArray[np.float64]:
    """Raw positions from one good sync read, retrying a lost reply.

    Outside the tick a failed read either returns stale values or, with no good read yet,
    faults (torque off, which is where set-up wants the motors anyway); both are retried, and
    the last fault is raised if every try fails. Before a retry the bus is left quiet for a
    moment, so that late replies land and are flushed by the next transmission instead of
    being taken for the next transaction's (a ping would read a state reply as a model number).
    """
    fault: BusFault | None = None
    for attempt in range(_READ_TRIES):
        if attempt:
            time.sleep(_LATE_REPLY_S)
        try:
            pos, _, _ = bus.read_state()
        except BusFault as exc:
            fault = exc
            continue
        if bus.stats.consecutive_failures == 0:
            return pos
    raise fault or BusFault(f"no reply to the state sync read on {bus.port_name}", bus.ids)


def _models(bus: DynamixelBus) -> tuple[int, ...]:
    models = []
    for dxl_id in bus.ids:
        model = bus.ping(dxl_id, tries=_READ_TRIES)
        if model is None:
            raise CalibrationError(
                f"motor {dxl_id} does not answer on {bus.port_name} at {bus.baud} baud; check "
                f"its ID, baud rate and power (run `{doctor_command(leader=bus.port_name)}`)"
            )
        if model != MODEL_NUMBER:
            raise CalibrationError(f"motor {dxl_id} is model {model}, expected XM430-W350 (1020)")
        models.append(model)
    return tuple(models)


def calibrate_leader(
    bus: DynamixelBus,
    prompt: Callable[[str], object] = input,
    out: str | Path | None = None,
    *,
    spec: LeaderSpec | None = None,
    pose: Sequence[float] | None = None,
    min_move: float = MIN_MOVE_RAD,
    motions: Sequence[str] = POSITIVE_MOTION,
    pose_description: str = POSE_DESCRIPTION,
) -> LeaderCalibration:
    """Guide the operator through calibration on a connected ``bus`` and save the file.

    Torque goes off first (the arm is moved by hand). Step 1: the arm in the calibration pose
    (``pose``, default the spec's home q = 0) → offsets. Step 2, per joint: moved in its
    positive direction → direction = sign of the change; a change under ``min_move`` rad, or a
    larger one on another joint, is refused and asked again (``MOVE_ATTEMPTS`` times).
    ``prompt`` is called with each instruction and must return when the operator is ready
    (``input`` at a terminal). Returns the calibration, already written to ``out`` (default
    `default_calibration_path()`). ``motions`` and ``pose_description`` word the prompts for
    another arm (a joint-copy replica: its spec is a `ReplicaChain`).
    """
    spec = spec if spec is not None else load_leader_spec()
    n = len(bus.ids)
    pose_q = np.zeros(n) if pose is None else np.asarray(pose, dtype=float).reshape(n)
    check_spec_fits(spec, n)
    models = _models(bus)
    bus.torque_off()
    where = "the home pose" if pose is None else f"the calibration pose q = {pose_q.tolist()}"
    prompt(f"Step 1/2: put the leader arm in {where} ({pose_description}) "
           "and hold it still, then press Enter")
    home = read_positions(bus)
    directions = []
    for j in range(n):
        motion = motions[j] if j < len(motions) else "move it"
        message = (f"Step 2/2, joint {j} (motor {bus.ids[j]}): move it in its positive "
                   f"direction by at least {math.degrees(min_move):.0f}° ({motion}), "
                   "then press Enter")
        for _ in range(MOVE_ATTEMPTS):
            before = read_positions(bus)
            prompt(message)
            change = read_positions(bus) - before
            moved = abs(change[j])
            others = [k for k in range(n) if k != j and abs(change[k]) > moved]
            if moved >= min_move and not others:
                directions.append(1 if change[j] > 0 else -1)
                break
            if others:
                why = f"joint {others[0]} moved more than joint {j}"
            else:
                why = f"joint {j} moved only {math.degrees(moved):.1f}°"
            message = (f"{why}; move joint {j} (motor {bus.ids[j]}) by at least "
                       f"{math.degrees(min_move):.0f}° in its positive direction ({motion}), "
                       "then press Enter")
        else:
            raise CalibrationError(
                f"joint {j} (motor {bus.ids[j]}): no clear move after {MOVE_ATTEMPTS} tries "
                f"({why}); nothing was saved"
            )
    d = np.asarray(directions, dtype=float)
    offsets = np.mod(home - d * pose_q, TWO_PI)
    offsets[offsets >= TWO_PI] = 0.0  # mod can round up to exactly 2π
    calibration = LeaderCalibration(
        ids=tuple(bus.ids),
        offsets=tuple(float(o) for o in offsets),
        directions=tuple(directions),
        leader_spec=spec.name,
        model_numbers=models,
        baud=bus.baud,
        created=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        calibration_pose=tuple(float(x) for x in pose_q),
    )
    calibration.save(out)
    return calibration
