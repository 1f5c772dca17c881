"""`acef bench view`: does the live view cost the control tick anything? Measured, not assumed.

The simulated operator drives the demo plan in real time at 1 kHz, three times: without a
view, with the web view and no browser, and with the web view drawn in headless Chromium
(on this machine the browser's software WebGL competes for the same 2 cores). Each run
reports the clock's missed deadlines and late wake-ups, and what `publish` itself costs on
the ticks that wrote a frame.
"""

from __future__ import annotations

import threading
import time
from pathlib import Path

import numpy as np

from acef.assembly.builder import ScriptedPlan, build_sim_teleop
from acef.assembly.cue import touch_clearance
from acef.assembly.demo import demo_plan
from acef.robots.registry import get_spec
from acef.teleop.clock import RateClock
from acef.view.live import LiveView

CONDITIONS = ("none", "web", "web+browser")


def _browse(url: str, drawn: threading.Event, done: threading.Event) -> None:
    from acef.view.browser import headless_page, wait_for_scene

    with headless_page(url) as page:
        wait_for_scene(page, timeout_s=300)
        drawn.set()
        done.wait()


def run_condition(condition: str, seconds: float, robot: str = "panda") -> dict:
    spec = get_spec(robot)
    system = build_sim_teleop(spec, ScriptedPlan(demo_plan(seconds, touch_clearance(spec))))
    loop = system.loop
    loop.clock = RateClock(1.0 / loop.dt, realtime=True)
    live = LiveView("web", loop, system.follower) if condition != "none" else None
    done, drawn, browser = threading.Event(), threading.Event(), None
    try:
        if condition == "web+browser":
            assert live is not None
            browser = threading.Thread(target=_browse, args=(live.url, drawn, done), daemon=True)
            browser.start()
            if not drawn.wait(320):
                raise TimeoutError("the browser drew no scene")
        publish = []
        loop.clock.start()
        for _ in range(round(seconds / loop.dt)):
            tick = loop.tick()
            if live is not None:
                start = time.perf_counter()
                if live.publish(tick):
                    publish.append(time.perf_counter() - start)
    finally:
        done.set()
        if browser is not None:
            browser.join(30)
        if live is not None:
            live.close()
    telemetry = loop.telemetry()
    tick = telemetry["stages"]["tick"]
    out = {
        "condition": condition, "ticks": telemetry["ticks"],
        "deadline_misses": telemetry["deadline_misses"],
        "late_wakeups": telemetry["late_wakeups"],
        "worst_lateness_us": telemetry["worst_lateness_us"],
        "tick_us_median": tick["median_us"], "tick_us_p99": tick["p99_us"],
        "frames_published": len(publish),
    }
    if publish:
        out["publish_us_median"] = float(np.median(publish) * 1e6)
        out["publish_us_p99"] = float(np.percentile(publish, 99) * 1e6)
    return out


def bench_view(seconds: float = 20.0, robot: str = "panda", rounds: int = 1) -> list[dict]:
    """Each condition `rounds` times, interleaved (none, web, web+browser, none, ...); the
    browser condition only where Debian's chromium is installed."""
    from acef.view.browser import CHROMIUM

    conditions = [c for c in CONDITIONS if c != "web+browser" or Path(CHROMIUM).exists()]
    return [run_condition(c, seconds, robot) for _ in range(rounds) for c in conditions]


def format_rows(rows: list[dict]) -> str:
    lines = [f"{'condition':<12} {'ticks':>6} {'missed':>7} {'late wake':>9} {'worst µs':>9} "
             f"{'tick p50':>8} {'tick p99':>8} {'frames':>6} {'publish p50/p99 µs':>19}"]
    for r in rows:
        publish = (f"{r['publish_us_median']:.1f} / {r['publish_us_p99']:.1f}"
                   if "publish_us_median" in r else "-")
        lines.append(
            f"{r['condition']:<12} {r['ticks']:>6} {r['deadline_misses']:>7} "
            f"{r['late_wakeups']:>9} {r['worst_lateness_us']:>9.0f} {r['tick_us_median']:>8.0f} "
            f"{r['tick_us_p99']:>8.0f} {r['frames_published']:>6} {publish:>19}")
    return "\n".join(lines)
