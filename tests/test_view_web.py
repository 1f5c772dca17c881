"""The web view in a real browser, as a person sees it: `acef teleop --input keyboard --view
web` in a terminal, the printed URL opened in headless Chromium, keys typed to move the robot.

Slow here (the browser parses the model in WebAssembly and draws with software WebGL: from
~10 s to ~1 min on a busy 2-core machine), so this is the one browser test, with every wait
bounded. It needs Debian's `chromium`: skipped without it, failed in CI (`.ci/run` installs it).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
from conftest import require_system_package

from acef.view.browser import (
    CHROMIUM,
    URL,
    TerminalSession,
    headless_page,
    pixels,
    scene_region,
    wait_for_scene,
)


def changed(a: np.ndarray, b: np.ndarray) -> float:
    """Share of the scene's pixels that changed visibly between two screenshots."""
    diff = np.abs(scene_region(a).astype(int) - scene_region(b).astype(int)).max(axis=2)
    return float((diff > 40).mean())


def moved(page, before: np.ndarray, idle: float, timeout_s: float = 180.0) -> np.ndarray:
    """The first screenshot whose scene changed from `before` clearly more than the scene
    flickers at rest, or the last one by the deadline: a busy machine draws late."""
    deadline = time.monotonic() + timeout_s
    while True:
        after = pixels(page)
        if changed(before, after) > max(0.01, 5 * idle) or time.monotonic() > deadline:
            return after
        time.sleep(1.0)


def test_web_view_shows_the_robot_and_follows_the_keys(tmp_path):
    require_system_package(Path(CHROMIUM).exists(), f"no {CHROMIUM}", "chromium")
    session = TerminalSession(["teleop", "--input", "keyboard", "--view", "web"])
    try:
        url = URL.search(session.wait_for(URL.pattern, timeout_s=120))[1]
        assert url.startswith("http://127.0.0.1:")
        with headless_page(url) as page:
            blank_page = page.context.new_page()
            blank = pixels(blank_page)
            blank_page.close()
            before = wait_for_scene(page, timeout_s=300)
            pixels(page, tmp_path / "before.png")
            time.sleep(2.0)
            still = pixels(page)
            # the robot (and its ghost target) up 10 cm and 10 cm to its left
            session.send("r" * 20 + "a" * 20, pause_s=0.05)
            session.wait_for(r"\(a\)", count=20)
            after = moved(page, before, changed(before, still))
            pixels(page, tmp_path / "after.png")
    finally:
        session.close()
    assert changed(before, blank) > 0.5  # a drawn scene, not an empty page
    shift, idle = changed(before, after), changed(before, still)
    # the output's last line: where the target and the robot ended, to tell sim from view
    assert shift > 0.01 and shift > 5 * idle, (shift, idle, session.output[-300:])
