"""Shared fixtures: one small dataset recorded as a user records it, `acef record`."""

from __future__ import annotations

import os
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

import pytest

RECORDED_EPISODES = 2
RECORDED_SEED = 0
RECORDED_IMAGE = 32


def torque_enables(emulator, ids: tuple[int, ...] = (1, 2, 3)) -> list[int]:
    """Each emulated motor's Torque Enable register (a `DynamixelEmulator`)."""
    return [emulator.register(i, "torque_enable") for i in ids]


def eventually(check: Callable[[], bool], timeout: float = 1.0) -> bool:
    """Poll `check` until it holds or `timeout` s pass: an emulator applies a packet (a
    broadcast torque off, which has no reply) a moment after the driver wrote it."""
    deadline = time.perf_counter() + timeout
    while not check():
        if time.perf_counter() > deadline:
            return False
        time.sleep(0.0005)
    return True


def acef_cli(*args: str, timeout: float = 600) -> subprocess.CompletedProcess:
    """`acef ARGS` in a fresh interpreter, as a user runs it: no MUJOCO_GL (the CLI picks
    off-screen GL itself, before mujoco loads)."""
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    return subprocess.run([sys.executable, "-m", "acef.cli", *args], capture_output=True,
                          text=True, timeout=timeout, env=env, check=False)


@pytest.fixture(scope="session")
def lift_recording(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, str]:
    """Two Lift episodes by the default (task-solving) operator on a Panda, 32×32 cameras;
    (dataset folder, what `acef record` printed)."""
    out = tmp_path_factory.mktemp("lift") / "data"
    run = acef_cli("record", "--task", "lift", "--robot", "panda", "--episodes",
                   str(RECORDED_EPISODES), "--seed", str(RECORDED_SEED), "--image-size",
                   str(RECORDED_IMAGE), "--out", str(out))
    assert run.returncode == 0, run.stderr[-3000:]
    return out, run.stdout


def in_ci() -> bool:
    """True where CI runs the suite (`CI=true`, as `.ci/run` is run)."""
    return os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")


def require_system_package(present: bool, missing: str, package: str) -> None:
    """A test that needs a Debian package: skipped with the line that installs it on a
    newcomer's machine, failed in CI, where `.ci/run` installs it and the test must run."""
    if present:
        return
    fix = f"{missing}: install it with `sudo apt-get install {package}`"
    if in_ci():
        pytest.fail(f"{fix} (CI must run this test; .ci/run installs it)", pytrace=False)
    pytest.skip(fix)
