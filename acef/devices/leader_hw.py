"""The real leader arm: the teleop `Leader` protocol over the Dynamixel bus and a calibration.

It refuses to start rather than render forces on a wrong model of the arm: without a
calibration file, with one for another arm, or when the arm reads a pose outside its joint
limits (a slipped horn, a swapped motor, a stale file). The check runs before torque goes on.
Torque goes off on every exit path: `safe_stop`, the context manager, and the bus's own
atexit/signal handlers and fault handling.
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from acef.devices.calibration import (
    CalibrationError,
    CalibrationMismatchError,
    CalibrationMissingError,
    LeaderCalibration,
    default_calibration_path,
    load_calibration,
    read_positions,
)
from acef.devices.commands import calibrate_command
from acef.devices.dynamixel.bus import DynamixelBus, PositionServo
from acef.devices.hand.trigger import TriggerCalibration, TriggerInput, TriggerSpring
from acef.errors import NonFiniteError
from acef.leader.arm import LeaderArm
from acef.leader.reading import LeaderReading
from acef.leader.spec import LeaderSpec

LIMIT_MARGIN_RAD = 0.15
"""How far (rad, ≈ 9°) past a joint limit a start-up reading may be before it is refused: the
mechanical stops sit a little beyond the spec's limits, and calibration is done by hand."""

TRIGGER_FILE_VERSION = 1


def trigger_calibration_file(leader_calibration_path: str | Path | None = None) -> Path:
    """The trigger calibration sits next to the leader's: ``<leader stem>.trigger.json``."""
    leader = (
        Path(leader_calibration_path) if leader_calibration_path is not None
        else default_calibration_path()
    )
    return leader.with_name(leader.stem + ".trigger.json")


def save_trigger_calibration(
    calibration: TriggerCalibration,
    path: str | Path,
    *,
    trigger_id: int | None = None,
    spring: TriggerSpring | None = None,
) -> Path:
    """Write a trigger calibration file (open/closed motor angles in rad, the spring)."""
    spring = spring or TriggerSpring()
    data: dict[str, Any] = {
        "version": TRIGGER_FILE_VERSION,
        **calibration.to_dict(),
        "goal_current_a": spring.goal_current_a,
        "position_p_gain": spring.position_p_gain,
    }
    if trigger_id is not None:
        data["id"] = trigger_id
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text(json.dumps(data, indent=2) + "\n", "utf-8")
    return target


def load_trigger_calibration(
    path: str | Path, trigger_id: int | None = None
) -> tuple[TriggerCalibration, TriggerSpring]:
    """Read a trigger calibration; a missing or invalid file is one clear error."""
    source = Path(path)
    example = '{"version": 1, "open_rad": <released>, "closed_rad": <fully pulled>}'
    try:
        data = json.loads(source.read_text("utf-8"))
    except FileNotFoundError:
        raise CalibrationMissingError(
            f"no trigger calibration at {source}; the trigger (motor "
            f"{trigger_id if trigger_id is not None else '?'}) needs its open and closed "
            f"positions (rad, as the motor reads them): write {example} there, e.g. with "
            "acef.devices.leader_hw.save_trigger_calibration(TriggerCalibration.from_samples("
            "...), path)"
        ) from None
    except json.JSONDecodeError as exc:
        raise CalibrationError(f"{source}: not valid JSON ({exc})") from None
    try:
        if not isinstance(data, dict) or data.get("version") != TRIGGER_FILE_VERSION:
            raise ValueError(f"expected a JSON object with version {TRIGGER_FILE_VERSION}")
        if trigger_id is not None and data.get("id", trigger_id) != trigger_id:
            raise ValueError(f"it is for motor {data['id']}, not {trigger_id}")
        calibration = TriggerCalibration.from_dict(data)
        defaults = TriggerSpring()
        spring = TriggerSpring(
            float(data.get("goal_current_a", defaults.goal_current_a)),
            int(data.get("position_p_gain", defaults.position_p_gain)),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise CalibrationError(
            f"{source}: invalid trigger calibration ({exc}); expected {example}"
        ) from None
    return calibration, spring


class BusTrigger:
    """`GripperInput` for the trigger servo on the leader's bus: closure from the position that
    came back in the leader's own sync read this tick (call after `DynamixelLeader.read`)."""

    def __init__(self, bus: DynamixelBus, trigger_id: int, trigger: TriggerInput) -> None:
        if trigger_id not in bus.servos:
            raise ValueError(f"motor {trigger_id} is not a position servo on this bus")
        self.bus = bus
        self.trigger_id = trigger_id
        self.trigger = trigger

    def closure(self) -> float:
        return self.trigger.gripper(self.bus.servo_position(self.trigger_id))


def trigger_servo(trigger: TriggerInput) -> PositionServo:
    """The bus set-up for a trigger: mode 5, goal = open position, constant current cap."""
    cmd = trigger.servo_command()
    return PositionServo(
        cmd.goal_position_rad, cmd.goal_current_a, cmd.position_p_gain, cmd.operating_mode
    )


class DynamixelLeader:
    """`Leader` on XM430 motors: one sync read per `read`, one sync write per `command_torque`.

    Use as a context manager (or `start` / `close`). `connect` opens the bus, checks the arm
    against the calibration with torque off and resolves each motor's turn count once; reads
    work from then on. `arm_motors` puts the motors in current control (zero current) and starts the
    bus watchdog: from then on the host must talk at least every 100 ms, so arm last, right
    before the first tick. `start` is both.
    """

    def __init__(
        self,
        bus: DynamixelBus,
        calibration: LeaderCalibration,
        *,
        arm: LeaderArm | None = None,
        limit_margin: float = LIMIT_MARGIN_RAD,
        trigger: BusTrigger | None = None,
    ) -> None:
        self.bus = bus
        self.trigger = trigger  # the trigger on this bus, if any (a `GripperInput`)
        self.calibration = calibration
        self.arm = arm if arm is not None else LeaderArm()
        self.limit_margin = limit_margin
        calibration.check_spec(self.arm.spec)
        if tuple(bus.ids) != tuple(calibration.ids):
            raise CalibrationMismatchError(
                f"the bus drives motors {list(bus.ids)} but the calibration is for "
                f"{list(calibration.ids)}; re-run calibration: "
                f"`{calibrate_command(bus.port_name)}`"
            )
        self._turns = np.zeros(len(calibration.ids), dtype=np.int64)
        self._t0 = 0.0
        self._connected = False
        self.armed = False

    # ------------------------------------------------------------------------ lifecycle
    def start(self) -> DynamixelLeader:
        """Connect, verify the pose against the calibration (torque off), then arm the motors."""
        return self.connect().arm_motors()

    def connect(self) -> DynamixelLeader:
        """Open the bus and verify the pose against the calibration, torque off; not armed."""
        self.armed = False
        self.bus.__enter__()  # connects unless already connected
        self.bus.torque_off()
        raw = read_positions(self.bus)
        cal, arm = self.calibration, self.arm
        turns = cal.turns(raw, arm.joint_lower, arm.joint_upper)
        q = cal.joint_positions(raw, turns)
        low, high = arm.joint_lower - self.limit_margin, arm.joint_upper + self.limit_margin
        outside = [j for j in range(q.size) if not low[j] <= q[j] <= high[j]]
        if outside:
            raise CalibrationMismatchError(
                f"leader arm reads q={np.round(q, 3).tolist()} rad, outside the joint limits "
                f"{arm.joint_lower.tolist()}..{arm.joint_upper.tolist()} (± {self.limit_margin} "
                f"rad) at joint(s) {outside}; if the arm is within its range, the calibration "
                "does not match it (moved horn, swapped motor, another arm); re-run calibration: "
                f"`{calibrate_command(self.bus.port_name)}`"
            )
        self._turns = turns
        self._t0 = time.perf_counter()
        self._connected = True
        return self

    def arm_motors(self) -> DynamixelLeader:
        """Current control at zero current, bus watchdog on: the loop must tick from now on."""
        if not self._connected:
            raise RuntimeError("connect the leader before arming it")
        self.bus.configure()
        self.armed = True
        return self

    def rearm(self) -> DynamixelLeader:
        """Deliberately re-arm (after a `BusFault`, or a set-up pause that outlasted the bus
        watchdog): the same checks as `start`, pose against the calibration with torque off,
        then the motors armed again. Never called by the driver itself."""
        return self.start()

    def close(self) -> None:
        """Torque off and release the port; safe to call twice."""
        self._connected = self.armed = False
        self.bus.close()

    def __enter__(self) -> DynamixelLeader:
        try:
            return self.start()
        except BaseException:
            self.close()
            raise

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.close()

    # ----------------------------------------------------------------------- Leader API
    def read(self) -> LeaderReading:
        """Joint q (rad) and qd (rad/s) from one sync read; time in s since `connect`."""
        if not self._connected:
            raise RuntimeError("the leader is not connected (use `with`, start() or connect())")
        pos, vel, _ = self.bus.read_state()
        cal = self.calibration
        return LeaderReading(
            q=cal.joint_positions(pos, self._turns),
            qd=cal.joint_velocities(vel),
            time=time.perf_counter() - self._t0,
        )

    def command_torque(self, tau: ArrayLike) -> None:
        """Joint torques (N·m), clipped to the arm's limit, as motor currents in one sync write.

        A non-finite torque is never sent: the motors go torque-off and `NonFiniteError` says so.
        """
        if not self.armed:
            raise RuntimeError("the leader is not armed (use `with`, start() or arm_motors())")
        if not np.all(np.isfinite(tau)):
            self.safe_stop()
            raise NonFiniteError("leader command", "leader torque", np.asarray(tau).tolist())
        amps = self.arm.torque_to_current(self.arm.clip_torque(tau))
        self.bus.write_currents(self.calibration.motor_values(amps))

    def safe_stop(self) -> None:
        """Torque off; reads still work, commands raise until `rearm` re-checks and re-arms."""
        self.armed = False
        self.bus.torque_off()


def open_leader(
    port: str,
    *,
    calibration_path: str | Path | None = None,
    spec: LeaderSpec | None = None,
    baud: int | None = None,
    trigger_id: int | None = None,
    trigger_calibration_path: str | Path | None = None,
    **bus_options: Any,
) -> DynamixelLeader:
    """A `DynamixelLeader` on ``port`` from the saved calibration (motor IDs and baud from it).

    The calibration is loaded before the port is touched, so a missing file is refused with the
    command that creates it. Not started: use ``with open_leader(port) as leader:``.
    ``bus_options`` go to `DynamixelBus` (e.g. ``latency_policy="warn"``).

    ``trigger_id``: a gripper trigger motor on the same bus, in current-based position mode
    springing back to its open position; its calibration is read from
    ``trigger_calibration_path`` (default: next to the leader's, see
    `trigger_calibration_file`), and ``leader.trigger`` is the loop's `GripperInput`.
    """
    calibration = load_calibration(calibration_path, port)
    servos, trigger = {}, None
    if trigger_id is not None:
        if trigger_id in calibration.ids:
            raise CalibrationError(
                f"trigger motor {trigger_id} is one of the leader's joints {list(calibration.ids)}"
            )
        path = trigger_calibration_path or trigger_calibration_file(calibration_path)
        trigger_cal, spring = load_trigger_calibration(path, trigger_id)
        trigger = TriggerInput(trigger_cal, spring)
        servos = {trigger_id: trigger_servo(trigger)}
    bus = DynamixelBus(
        port, calibration.ids, baud=baud or calibration.baud, servos=servos, **bus_options
    )
    bus_trigger = BusTrigger(bus, trigger_id, trigger) if trigger is not None else None
    return DynamixelLeader(bus, calibration, arm=LeaderArm(spec), trigger=bus_trigger)
