"""The `acef` command lines that device messages quote as fixes, built in one place so that
each is one the real parser accepts (a test parses every one that is printed)."""

from __future__ import annotations

import shlex


def calibrate_command(port: str | None = None, robot: str | None = None) -> str:
    """The command line that creates a leader calibration (with `robot`: a joint-copy
    leader's, a replica of that robot)."""
    command = f"acef calibrate leader --port {shlex.quote(port or 'PORT')}"
    if robot is not None:
        command += f" --leader-type joint-copy --robot {shlex.quote(robot)}"
    return command


def doctor_command(leader: str | None = None, imu: str | None = None,
                   imu_kind: str | None = None) -> str:
    """The command line that checks the leader and/or the IMU on these ports."""
    parts = ["acef", "doctor"]
    for flag, value in (("--leader", leader), ("--imu", imu), ("--imu-kind", imu_kind)):
        if value is not None:
            parts += [flag, shlex.quote(value)]
    return " ".join(parts)
