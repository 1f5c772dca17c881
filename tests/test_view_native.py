"""The native view (MuJoCo's own window) on a virtual display: Debian's `xvfb`, without which
the test is skipped, and failed in CI (`.ci/run` installs it)."""

from __future__ import annotations

import os
import shutil
import subprocess
import time

import numpy as np
import pytest
from conftest import require_system_package

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.demo import demo_plan
from acef.view.live import LiveView


@pytest.fixture
def display(monkeypatch):
    require_system_package(shutil.which("Xvfb") is not None, "no Xvfb", "xvfb")
    read, write = os.pipe()
    xvfb = subprocess.Popen(["Xvfb", "-displayfd", str(write), "-screen", "0", "1024x768x24",
                             "-nolisten", "tcp"], pass_fds=(write,), stderr=subprocess.DEVNULL)
    os.close(write)
    with os.fdopen(read) as f:
        number = f.readline().strip()
    monkeypatch.setenv("DISPLAY", f":{number}")
    yield f":{number}"
    xvfb.terminate()
    xvfb.wait(10)


def grab(display: str) -> np.ndarray:
    from PIL import ImageGrab

    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB")).astype(int)


def test_native_view_opens_a_window_that_shows_the_robot_moving(display):
    empty = grab(display)
    system = build_sim_teleop("panda", ScriptedPlan(demo_plan()))
    view = LiveView("native", system.loop, system.follower)
    try:
        assert view.url == ""
        frames = []
        start = time.monotonic()
        for second in range(8):  # the demo plan's first 8 s in real time, however fast ticks are
            while system.loop.sim_time < second + 1.0:
                view.publish(system.loop.tick())
                time.sleep(max(0.0, system.loop.sim_time - (time.monotonic() - start)))
            if second in (3, 7):
                frames.append(grab(display))
        assert view.alive
    finally:
        view.close()
    assert np.abs(frames[0] - empty).max(axis=2).mean() > 20  # a window with a scene
    moved = (np.abs(frames[1] - frames[0]).max(axis=2) > 40).mean()
    assert moved > 0.002, moved  # the robot moved between the two grabs
