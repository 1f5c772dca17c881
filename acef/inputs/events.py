"""Episode controls, whatever the device: a queue of named requests the recording loop applies.

Names: "start", "success" (save as a success), "failure" (save as a failure), "toggle"
(start, or save as a success: for one button), "discard" (drop the open episode: it leaves no
trace), "stop" (end the session). A device's thread pushes; the loop pops between ticks.
"""

from __future__ import annotations

from collections import deque

EPISODE_EVENTS = ("start", "success", "failure", "toggle", "discard", "stop")


class EpisodeEvents:
    """A thread-safe queue of episode requests (deque appends and pops are atomic)."""

    def __init__(self) -> None:
        self._pending: deque[str] = deque()

    def push(self, event: str) -> None:
        if event not in EPISODE_EVENTS:
            raise ValueError(f"unknown episode event '{event}'")
        self._pending.append(event)

    def pop(self) -> list[str]:
        events = []
        while self._pending:
            events.append(self._pending.popleft())
        return events
