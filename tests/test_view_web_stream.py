"""The web view stays connected for as long as `acef demo` runs: its motion ends well before the
demo does (the weight-response runs and the summary follow), and a view closed with the motion
showed the browser DISCONNECTED while the terminal still worked. Checked on the viewer's own
state stream over loopback, as the browser page reads it (no browser needed)."""

from __future__ import annotations

import asyncio
import os
import subprocess
import sys
import threading

from websockets.asyncio.client import connect
from websockets.exceptions import ConnectionClosed

from acef.view.browser import URL

STATE_ACK = "state_ack"  # what the page answers each state payload with (mujoco studio)


def _watch_state(url: str) -> int:
    """State payloads received until the viewer closes the stream."""
    async def watch() -> int:
        payloads = 0
        ws_url = url.replace("http://", "ws://").rstrip("/") + "/state?sid=acef-test"
        async with connect(ws_url, max_size=None, open_timeout=60) as ws:
            try:
                async for message in ws:
                    if isinstance(message, bytes):
                        payloads += 1
                        await ws.send(STATE_ACK)
            except ConnectionClosed:
                pass
        return payloads
    return asyncio.run(watch())


def test_the_web_view_stays_connected_until_the_demo_ends(tmp_path):
    out = tmp_path / "demo"
    env = {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}
    demo = subprocess.Popen(
        [sys.executable, "-m", "acef.cli", "demo", "--view", "web", "--seconds", "3",
         "--out", str(out)], stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
        env=env)
    printed: list[str] = []
    try:
        assert demo.stdout is not None
        for line in demo.stdout:
            printed.append(line)
            if found := URL.search(line):
                break
        else:
            raise AssertionError("no view URL printed:\n" + "".join(printed[-20:]))
        rest = threading.Thread(target=lambda: printed.extend(demo.stdout), daemon=True)
        rest.start()
        payloads = _watch_state(found[1])
        # the stream closed: by then the demo has done all its work, its summary included
        assert (out / "summary.json").is_file(), "the view closed while the demo still ran"
        assert payloads > 0
        assert demo.wait(timeout=300) == 0, "".join(printed[-20:])
    finally:
        if demo.poll() is None:
            demo.kill()
            demo.wait()
