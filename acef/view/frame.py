"""One frame of what the operator sees, in shared memory between the loop and the view process.

The control thread writes (at most 60 times a second: a copy of MuJoCo's integration state,
a dozen numbers, and the status text when it changed); the view process reads. A sequence
lock keeps the two apart without ever making the writer wait: the writer makes the counter
odd, copies, makes it even; a reader that saw the counter odd or changed reads again.

Numbers (`FIELDS`, in order): the EE target (robot base frame, m), the cue's force (robot
frame, N), the feedback factor, the gripper command, the clutch (1 engaged), the loop's rate
(Hz) and its missed deadlines, recording (1 while an episode is open), episodes saved, haptics
(1 with a leader), sim time (s).
"""

from __future__ import annotations

from dataclasses import dataclass
from multiprocessing import shared_memory

import numpy as np

FIELDS = {"target": 3, "force": 3, "factor": 1, "gripper": 1, "clutch": 1, "rate_hz": 1,
          "misses": 1, "recording": 1, "episodes": 1, "haptics": 1, "sim_time": 1}
SLICES: dict[str, slice] = {}
_start = 0
for _name, _size in FIELDS.items():
    SLICES[_name] = slice(_start, _start + _size)
    _start += _size
N_NUMBERS = _start
TEXT_BYTES = 4096


@dataclass
class Frame:
    """A reader's copy: the state vector, the numbers by name, and the text."""

    state: np.ndarray
    numbers: np.ndarray
    text: str
    seq: int

    def __getitem__(self, name: str) -> np.ndarray:
        return self.numbers[SLICES[name]]


class SharedFrame:
    """Create with `state_size` (the writer), or attach by `name` (the reader)."""

    def __init__(self, state_size: int, name: str | None = None):
        self.state_size = state_size
        size = 8 * (2 + state_size + N_NUMBERS) + TEXT_BYTES
        self.owner = name is None
        self.shm = shared_memory.SharedMemory(name=name, create=self.owner, size=size)
        buf = self.shm.buf
        self._header = np.ndarray((2,), np.int64, buf, 0)  # sequence, text length
        self.state = np.ndarray((state_size,), np.float64, buf, 16)
        self.numbers = np.ndarray((N_NUMBERS,), np.float64, buf, 16 + 8 * state_size)
        self._text = np.ndarray((TEXT_BYTES,), np.uint8, buf, 16 + 8 * (state_size + N_NUMBERS))
        if self.owner:
            self._header[:] = 0
        self._last_text: str | None = None

    @property
    def name(self) -> str:
        return self.shm.name

    def begin(self) -> None:
        """Start a write: readers that look now will retry."""
        self._header[0] += 1

    def end(self, text: str | None = None) -> None:
        """Finish a write; `text` is stored when it differs from the last one."""
        if text is not None and text != self._last_text:
            data = text.encode()[:TEXT_BYTES]
            self._text[: len(data)] = np.frombuffer(data, np.uint8)
            self._header[1] = len(data)
            self._last_text = text
        self._header[0] += 1

    def read(self, after: int = -1, tries: int = 100) -> Frame | None:
        """A consistent copy if a frame newer than sequence `after` was written, else None."""
        for _ in range(tries):
            seq = int(self._header[0])
            if seq % 2 or seq == after or seq == 0:
                if seq == after or seq == 0:
                    return None
                continue
            state, numbers = self.state.copy(), self.numbers.copy()
            text = bytes(self._text[: int(self._header[1])]).decode(errors="replace")
            if int(self._header[0]) == seq:
                return Frame(state, numbers, text, seq)
        return None

    def close(self) -> None:
        # numpy views must go before the buffer can be released
        del self._header, self.state, self.numbers, self._text
        self.shm.close()
        if self.owner:
            self.shm.unlink()
