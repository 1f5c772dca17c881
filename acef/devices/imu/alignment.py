"""Alignment of the wrist IMU to the operator's hand, and the reference-pose calibration.

Frames (all quaternions w, x, y, z, ``q_AB`` maps B-frame vectors into frame A):

- W, the IMU's world: gravity up, heading as the sensor's fusion defines it (magnetic north or
  wherever it booted). The reader gives ``q_WS``.
- S, the sensor chip's axes; H, the hand frame (e.g. x forward along the fingers, z up off the
  back of the hand). The strap fixes ``q_SH`` = ``mount``, from config.
- H0, the hand frame at the reference pose, captured by ``calibrate()``:
  ``q_WH0 = q_WS(ref) ⊗ q_SH``.

Output: ``q_H0H = q_WH0⁻¹ ⊗ q_WS ⊗ q_SH``, the hand's rotation since the reference pose, in the
reference hand frame. It is the identity at calibration, and W's arbitrary heading cancels out.
A retargeter then commands ``q_base,ee = q_base,ee0 ⊗ q_H0H``, which moves the end effector about
the robot's axes as the hand moves about the operator's axes if the reference pose matches the
robot's home orientation.

The per-sample product is linear in ``q_WS``, so it is precomputed as one 4×4 matrix:
one small matrix-vector product per sample (scipy is used only at calibration).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from acef.errors import AcefError


class NotCalibratedError(AcefError, RuntimeError):
    """Orientation requested before a reference pose was captured."""


def left_matrix(a: ArrayLike) -> np.ndarray:
    """L(a) with ``a ⊗ q = L(a) @ q``."""
    w, x, y, z = np.asarray(a, dtype=float)
    return np.array([[w, -x, -y, -z], [x, w, -z, y], [y, z, w, -x], [z, -y, x, w]])


def right_matrix(b: ArrayLike) -> np.ndarray:
    """R(b) with ``q ⊗ b = R(b) @ q``."""
    w, x, y, z = np.asarray(b, dtype=float)
    return np.array([[w, -x, -y, -z], [x, w, z, -y], [y, -z, w, x], [z, y, -x, w]])


def _unit(q: ArrayLike, what: str) -> np.ndarray:
    a = np.asarray(q, dtype=float)
    if a.shape != (4,) or not np.all(np.isfinite(a)):
        raise ValueError(f"{what} must be 4 finite numbers (w, x, y, z), got {q!r}")
    n = np.linalg.norm(a)
    if abs(n - 1.0) > 0.05:
        raise ValueError(f"{what} has norm {n:.3f}, not a rotation")
    return a / n


class ImuAlignment:
    """Fixed mounting rotation plus a captured reference pose; see the module doc for frames."""

    def __init__(
        self, mount: ArrayLike = (1.0, 0.0, 0.0, 0.0), reference: ArrayLike | None = None
    ) -> None:
        self._mount = _unit(mount, "mount")
        self._reference: np.ndarray | None = None
        self._matrix: np.ndarray | None = None
        if reference is not None:
            self._set_reference(_unit(reference, "reference"))

    @classmethod
    def from_mount_euler(
        cls, seq: str, angles: Sequence[float], degrees: bool = True
    ) -> ImuAlignment:
        """Mount given as Euler angles in scipy's ``seq`` convention (e.g. "xyz", "ZYX")."""
        rot = Rotation.from_euler(seq, angles, degrees=degrees)
        return cls(rot.as_quat(scalar_first=True))

    @property
    def mount(self) -> np.ndarray:
        """``q_SH``, the hand frame in the sensor frame."""
        return self._mount.copy()

    @property
    def reference(self) -> np.ndarray | None:
        """``q_WH0``, the hand at the reference pose in the IMU world, or None."""
        return None if self._reference is None else self._reference.copy()

    @property
    def is_calibrated(self) -> bool:
        """Whether a reference pose is set."""
        return self._reference is not None

    def calibrate(self, q_imu: ArrayLike) -> np.ndarray:
        """Capture the current pose as reference; returns ``q_WH0``.

        ``q_imu`` is one reading (4,) or several (N, 4) taken while the hand is held still,
        averaged (scipy's rotation mean) to beat sensor noise.
        """
        arr = np.asarray(q_imu, dtype=float)
        if arr.ndim == 2 and len(arr) > 1:
            for row in arr:
                _unit(row, "calibration sample")
            q_ws = Rotation.from_quat(arr, scalar_first=True).mean().as_quat(scalar_first=True)
        else:
            q_ws = _unit(arr.reshape(-1), "calibration sample")
        ref = (right_matrix(self._mount) @ q_ws).astype(float)
        self._set_reference(ref / np.linalg.norm(ref))
        return self._reference.copy()  # type: ignore[union-attr]

    def _set_reference(self, ref: np.ndarray) -> None:
        self._reference = ref
        ref_inv = ref * np.array([1.0, -1.0, -1.0, -1.0])
        self._matrix = left_matrix(ref_inv) @ right_matrix(self._mount)

    def hand(self, q_imu: np.ndarray) -> np.ndarray:
        """``q_H0H`` for one reading (4,) or a batch (N, 4): the hot path, one matrix product."""
        m = self._matrix
        if m is None:
            raise NotCalibratedError("capture a reference pose with calibrate() first")
        return q_imu @ m.T

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready form, so a calibration survives restarts."""
        ref = None if self._reference is None else self._reference.tolist()
        return {"mount_wxyz": self._mount.tolist(), "reference_wxyz": ref}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> ImuAlignment:
        """Inverse of ``to_dict``."""
        return cls(d["mount_wxyz"], d.get("reference_wxyz"))

    def save(self, path: str | Path) -> None:
        """Write ``to_dict()`` as JSON."""
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    @classmethod
    def load(cls, path: str | Path) -> ImuAlignment:
        """Read a file written by ``save``."""
        return cls.from_dict(json.loads(Path(path).read_text()))
