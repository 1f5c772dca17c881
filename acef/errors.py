"""The errors a user can act on. The `acef` command prints these as one line (exit 2); any
other exception is a bug and keeps its traceback.

- `InputError`: a bad value, option, file or spec; the message names it and the fix.
- `DeviceError`: hardware or link trouble (a missing port, a lost motor, a stale stream).
- `SafetyStop`: the loop stopped itself to stay safe; the leader's torque is already off.
"""

from __future__ import annotations


class AcefError(Exception):
    """A problem the user can fix; its message says what and how."""


class InputError(AcefError, ValueError):
    """A bad value, option, file or spec."""


class DeviceError(AcefError, RuntimeError):
    """Hardware or link trouble."""


class SafetyStop(AcefError, RuntimeError):  # noqa: N818 (a stop, not an error of the user)
    """The loop stopped to stay safe (leader torque off, follower holding)."""


class NonFiniteError(SafetyStop):
    """A NaN or infinity appeared in the loop; it never reaches a motor."""

    def __init__(self, stage: str, name: str, value: object):
        self.stage, self.name, self.value = stage, name, value
        super().__init__(
            f"non-finite {name} at the {stage} stage ({value}); the leader's torque is off "
            "and the follower holds its last target"
        )
