"""An emulator in a child process: its own interpreter and GIL, as a robot's controller has
its own computer. The parent drives it through `call` (fault injection, ground truth) over a
pipe; the robot's client library talks to it over its real sockets.

A C++ client that holds the GIL while it waits for its server (ur_rtde) cannot share a process
with that server at all; a Python one (xarm-python-sdk) can, but a 1 kHz physics thread then
competes with the loop for the GIL, which a real controller never does.
"""

from __future__ import annotations

import contextlib
import importlib
import multiprocessing as mp
import random
import socket
import threading
from types import TracebackType
from typing import Any

from acef.errors import DeviceError

START_TIMEOUT_S = 60.0  # a fresh interpreter imports numpy, mujoco and acef, then compiles


def loopback_host(*ports: int) -> str:
    """A loopback address (127.x.y.z) where `ports` are free: emulators that must keep a
    robot's fixed port numbers (the xArm's 30003, RTDE's 30004) run side by side this way."""
    rng = random.Random()
    for _ in range(100):
        host = f"127.{rng.randint(1, 254)}.{rng.randint(0, 255)}.{rng.randint(1, 254)}"
        probes = [socket.socket(socket.AF_INET, socket.SOCK_STREAM) for _ in ports]
        try:
            for probe, port in zip(probes, ports, strict=True):
                probe.bind((host, port))
            return host
        except OSError:
            continue
        finally:
            for probe in probes:
                probe.close()
    raise DeviceError(f"no loopback address with ports {ports} free")


def read_exactly(client: socket.socket, n: int) -> bytes | None:
    """`n` bytes from a stream socket, or None once the peer has closed it."""
    chunks, got = [], 0
    while got < n:
        chunk = client.recv(n - got)
        if not chunk:
            return None
        chunks.append(chunk)
        got += len(chunk)
    return b"".join(chunks)


def _serve(conn: Any, target: str, kwargs: dict) -> None:
    module, name = target.split(":")
    try:
        emulator = getattr(importlib.import_module(module), name)(**kwargs)
        emulator.start()
    except Exception as exc:
        conn.send(("error", f"{type(exc).__name__}: {exc}"))
        return
    conn.send(("ready", emulator.address()))
    try:
        while True:
            method, args = conn.recv()
            if method == "close":
                break
            try:
                conn.send(("ok", getattr(emulator, method)(*args)))
            except Exception as exc:
                conn.send(("error", f"{type(exc).__name__}: {exc}"))
    except EOFError:
        pass
    finally:
        emulator.close()


class EmulatorProcess:
    """`target` ("module:Class") built with `kwargs` and started in a child process.

    `address` is what the emulator's `address()` returned (host and ports); `call(name, ...)`
    runs one of its methods there and returns the result.
    """

    def __init__(self, target: str, **kwargs: Any):
        self._lock = threading.Lock()
        context = mp.get_context("spawn")
        self._conn, child = context.Pipe()
        self.process = context.Process(target=_serve, args=(child, target, kwargs),
                                       daemon=True, name=target)
        self.process.start()
        child.close()
        if not self._conn.poll(START_TIMEOUT_S):
            self.process.kill()
            raise DeviceError(f"the emulator {target} did not start in {START_TIMEOUT_S:.0f} s")
        kind, value = self._conn.recv()
        if kind != "ready":
            self.process.join(timeout=5.0)
            raise DeviceError(f"the emulator {target} failed to start: {value}")
        self.address: dict = value

    def call(self, method: str, *args: Any) -> Any:
        with self._lock:  # one request and its reply at a time, from any thread
            self._conn.send((method, args))
            kind, value = self._conn.recv()
        if kind != "ok":
            raise RuntimeError(f"emulator {method}{args}: {value}")
        return value

    def close(self) -> None:
        if self.process.is_alive():
            with contextlib.suppress(BrokenPipeError, OSError):
                self._conn.send(("close", ()))
            self.process.join(timeout=5.0)
            if self.process.is_alive():
                self.process.kill()
        self._conn.close()

    def __enter__(self) -> EmulatorProcess:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, exc: BaseException | None,
                 tb: TracebackType | None) -> None:
        self.close()
