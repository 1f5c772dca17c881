"""A fault-injecting proxy for the link, for tests and for trying a bad network by hand.

It sits between the leader and the robot server as a real ZeroMQ peer on 127.0.0.1 and
forwards every message, except as told: drop a share of them, delay them (with jitter, so
they also reorder), hold one back behind the next (reorder), send one twice (duplicate), or
pass nothing at all (`cut`: the cable is pulled, the TCP connections stay up). Each direction
has its own `Faults`; the random draws are seeded.
"""

from __future__ import annotations

import heapq
import random
import threading
import time
from dataclasses import dataclass, field

import zmq

from acef.link.transport import drain, leader_socket, robot_socket, send

DIRECTIONS = ("to_robot", "to_leader")


@dataclass
class Faults:
    drop: float = 0.0  # probability that a message is lost
    delay_s: float = 0.0  # added to every message
    jitter_s: float = 0.0  # a further uniform delay in [0, jitter_s]
    duplicate: float = 0.0  # probability that a message is sent twice
    reorder: float = 0.0  # probability that a message is held back behind the next one
    cut: bool = False  # nothing passes


@dataclass
class ProxyCounts:
    forwarded: int = 0
    dropped: int = 0
    duplicated: int = 0
    reordered: int = 0


@dataclass
class FaultProxy:
    listen: str  # where the leader connects
    server: str  # the robot server's address
    seed: int = 0
    faults: dict[str, Faults] = field(default_factory=lambda: {d: Faults() for d in DIRECTIONS})
    counts: dict[str, ProxyCounts] = field(
        default_factory=lambda: {d: ProxyCounts() for d in DIRECTIONS})

    def __post_init__(self) -> None:
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="link-proxy", daemon=True)
        self._ready = threading.Event()

    def set(self, **faults: object) -> None:
        """The same faults both ways (`set()` clears them)."""
        for direction in DIRECTIONS:
            self.faults[direction] = Faults(**faults)  # type: ignore[arg-type]

    def start(self) -> FaultProxy:
        self._thread.start()
        self._ready.wait(5.0)
        return self

    def stop(self) -> None:
        self._stop.set()
        self._thread.join(5.0)

    def __enter__(self) -> FaultProxy:
        return self.start()

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def _run(self) -> None:
        context = zmq.Context()
        front = robot_socket(context, self.listen)
        back = leader_socket(context, self.server)
        poller = zmq.Poller()
        poller.register(front, zmq.POLLIN)
        poller.register(back, zmq.POLLIN)
        rng = random.Random(self.seed)
        queue: list[tuple[float, int, str, bytes]] = []
        held: dict[str, bytes | None] = dict.fromkeys(DIRECTIONS)
        leader = [b""]  # the leader's routing id at the front
        order = [0]

        def schedule(direction: str, payload: bytes, now: float) -> None:
            f, c = self.faults[direction], self.counts[direction]
            if f.cut or rng.random() < f.drop:
                c.dropped += 1
                return
            copies = 2 if rng.random() < f.duplicate else 1
            c.duplicated += copies - 1
            if held[direction] is None and rng.random() < f.reorder:
                held[direction] = payload  # goes out after the next one
                c.reordered += 1
                return
            batch = [payload] * copies
            if held[direction] is not None:
                batch.append(held[direction])
                held[direction] = None
            for item in batch:
                due = now + f.delay_s + rng.uniform(0.0, f.jitter_s)
                order[0] += 1
                heapq.heappush(queue, (due, order[0], direction, item))

        self._ready.set()
        try:
            while not self._stop.is_set():
                wait_ms = 1 if not queue else max(0, min(1, int((queue[0][0] -
                                                                 time.perf_counter()) * 1e3)))
                poller.poll(wait_ms)
                now = time.perf_counter()
                for frames in drain(front):
                    leader[0] = frames[0]
                    schedule("to_robot", frames[-1], now)
                for frames in drain(back):
                    schedule("to_leader", frames[-1], now)
                while queue and queue[0][0] <= now:
                    _, _, direction, payload = heapq.heappop(queue)
                    self.counts[direction].forwarded += 1
                    if direction == "to_robot":
                        send(back, payload)
                    else:
                        send(front, leader[0], payload)
        finally:
            front.close(linger=0)
            back.close(linger=0)
            context.term()
