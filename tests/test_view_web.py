"""The web view in a real browser, as a person sees it: `acef teleop --input keyboard --view
web` in a terminal, the printed URL opened in headless Chromium, keys typed to move the robot.

Slow here (the browser parses the model in WebAssembly and draws with software WebGL: from
~10 s to ~1 min on a busy 2-core machine), so this is the one browser test, with every wait
bounded. It needs Debian's `chromium` (CI installs it).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest

from acef.view.browser import (
    CHROMIUM,
    URL,
    TerminalSession,
    headless_page,
    pixels,
    scene_region,
    wait_for_scene,
)

pytestmark = pytest.mark.skipif(
    not Path(CHROMIUM).exists(),
    reason=f"no {CHROMIUM}: install Debian's chromium (apt-get install chromium; .ci/run does)")


def changed(a: np.ndarray, b: np.ndarray) -> float:
    """Share of the scene's pixels that changed visibly between two screenshots."""
    diff = np.abs(scene_region(a).astype(int) - scene_region(b).astype(int)).max(axis=2)
    return float((diff > 40).mean())


def test_web_view_shows_the_robot_and_follows_the_keys(tmp_path):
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
            time.sleep(8.0)
            after = pixels(page, tmp_path / "after.png")
    finally:
        session.close()
    assert changed(before, blank) > 0.5  # a drawn scene, not an empty page
    moved, idle = changed(before, after), changed(before, still)
    assert moved > 0.01 and moved > 5 * idle, (moved, idle)
