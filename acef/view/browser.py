"""Looking at the web view as a person would: acef in a terminal, the page in headless Chromium.

For the tests and the README's screenshot (`python -m acef.view.browser --out PNG`): the
system's Chromium (Debian `chromium`) driven by Python playwright, software WebGL
(`--enable-unsafe-swiftshader`), a fresh profile. The page is one canvas with no DOM text to
wait on, and parsing the model in WebAssembly takes from seconds to ~40 s on a busy 2-core
machine, so `wait_for_scene` waits for pixels.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import re
import select
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np

CHROMIUM = "/usr/bin/chromium"
FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         "--enable-unsafe-swiftshader"]
SIZE = (960, 640)
URL = re.compile(r"live view: (http://\S+)")
SCREENSHOT_TIMEOUT_MS = 180_000  # a busy machine takes long to hand over a frame


class TerminalSession:
    """`acef ARGS` on a pseudo-terminal: keys in, the terminal's text out."""

    def __init__(self, args: list[str], env: dict[str, str] | None = None):
        master, slave = os.openpty()
        self.master = master
        self.process = subprocess.Popen(
            [sys.executable, "-m", "acef.cli", *args], stdin=slave, stdout=slave,
            stderr=slave, env={**os.environ, **(env or {})}, start_new_session=True)
        os.close(slave)
        self.output = ""
        self._lock = threading.Lock()
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        while True:
            ready, _, _ = select.select([self.master], [], [], 0.2)
            if not ready:
                if self.process.poll() is not None:
                    return
                continue
            try:
                data = os.read(self.master, 4096)
            except OSError:
                return
            if not data:
                return
            with self._lock:
                self.output += data.decode(errors="replace").replace("\r\n", "\n")

    def send(self, keys: str, pause_s: float = 0.05) -> None:
        for key in keys:
            os.write(self.master, key.encode())
            time.sleep(pause_s)

    def wait_for(self, pattern: str, timeout_s: float = 120.0, count: int = 1) -> str:
        """The output once `pattern` (a regex) has appeared `count` times."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            with self._lock:
                text = self.output
            if len(re.findall(pattern, text)) >= count:
                return text
            if self.process.poll() is not None:
                break
            time.sleep(0.1)
        raise TimeoutError(f"no '{pattern}' (x{count}) from acef; it printed:\n{self.output}")

    def close(self, timeout_s: float = 30.0) -> int:
        """q, then a wait; killed if it does not end."""
        if self.process.poll() is None:
            with contextlib.suppress(OSError):
                os.write(self.master, b"q")
            try:
                self.process.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.process.kill()
                self.process.wait()
        self._reader.join(timeout=2.0)
        os.close(self.master)
        return self.process.returncode


@contextlib.contextmanager
def headless_page(url: str, size: tuple[int, int] = SIZE) -> Iterator[object]:
    """A playwright page on `url` in the system's headless Chromium, with a fresh profile."""
    from playwright.sync_api import sync_playwright

    with sync_playwright() as p, tempfile.TemporaryDirectory(prefix="acef-chromium-") as profile:
        context = p.chromium.launch_persistent_context(
            profile, executable_path=CHROMIUM, args=FLAGS, headless=True,
            viewport={"width": size[0], "height": size[1]})
        try:
            page = context.new_page()
            page.goto(url)
            yield page
        finally:
            context.close()


def pixels(page: object, path: str | Path | None = None) -> np.ndarray:
    """A screenshot as an (H, W, 3) uint8 array (also written to `path` if given)."""
    import io

    from PIL import Image

    png = page.screenshot(  # type: ignore[attr-defined]
        path=None if path is None else str(path), timeout=SCREENSHOT_TIMEOUT_MS)
    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"))


def scene_region(image: np.ndarray) -> np.ndarray:
    """Where the robot is drawn: right of the status panel, above the viewer's status bar."""
    h, w = image.shape[:2]
    return image[int(0.3 * h): int(0.9 * h), int(0.25 * w):]


def scene_drawn(image: np.ndarray) -> bool:
    """A rendered scene, not a blank page or the black loading screen: varied, mostly lit."""
    region = scene_region(image).astype(float)
    dark = float((region.max(axis=2) < 30).mean())
    return region.std() > 25.0 and dark < 0.5


def wait_for_scene(page: object, timeout_s: float = 240.0, settle_s: float = 3.0) -> np.ndarray:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        image = pixels(page)
        if scene_drawn(image):
            time.sleep(settle_s)  # the first frames of a fresh page still stream in
            return pixels(page)
        time.sleep(2.0)
    raise TimeoutError(f"the web view drew no scene within {timeout_s:.0f} s")


def main(argv: list[str] | None = None) -> int:
    """The README's picture: keyboard teleop, the tool pressed into the table (the cue)."""
    parser = argparse.ArgumentParser(description=main.__doc__)
    parser.add_argument("--out", required=True)
    parser.add_argument("--robot", default="panda")
    args = parser.parse_args(argv)
    session = TerminalSession(["teleop", "--input", "keyboard", "--view", "web",
                               "--robot", args.robot])
    try:
        url = URL.search(session.wait_for(URL.pattern)).group(1)  # type: ignore[union-attr]
        with headless_page(url) as page:
            wait_for_scene(page)
            session.send("f" * 46, pause_s=0.08)  # 23 cm down: 2 cm into the table top
            session.wait_for(r"\(f\)", count=46)
            time.sleep(6.0)
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            pixels(page, args.out)
    finally:
        session.close()
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
