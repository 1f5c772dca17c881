"""What every real follower shares beyond its vendor's library: its joint limits as the robot
server reports them, no known table, and `with` closing it on every way out."""

from __future__ import annotations

from types import TracebackType
from typing import Self

import numpy as np


class RealFollower:
    """Base of the real followers: `lower`/`upper` are set by the subclass; `close` stops the
    arm and lets go of the robot."""

    lower: np.ndarray
    upper: np.ndarray

    @property
    def table_top_in_base(self) -> float | None:
        """A real robot's table is not modelled: the operator finds it by touch."""
        return None

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        return self.lower.copy(), self.upper.copy()

    def close(self) -> None:
        raise NotImplementedError

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
