"""Guided glove calibration, and the glove opened for a hardware session.

The person holds three poses and the glove's samples are averaged.

Saved like the leader's calibration (JSON, written whole then renamed), by default at
``$XDG_CONFIG_HOME/acef/hand_calibration.json`` (``~/.config`` when unset). The file records the
glove's joint counts, so a calibration made with another glove is refused with one message.
"""

from __future__ import annotations

import contextlib
import os
import time
from collections.abc import Callable
from pathlib import Path

from acef.devices.hand.glove import GloveStaleError, UdpJsonGlove
from acef.devices.hand.glove_hand import GloveHand
from acef.errors import InputError
from acef.retarget.hand import HandCalibration, make_retargeter
from acef.robots.model import compile_hand
from acef.robots.spec import RobotSpec

POSES = (
    ("open", "open the hand flat, fingers together, thumb alongside the index"),
    ("fist", "make a fist, the thumb curled across the fingers"),
    ("opposition", "open the fingers, turn the thumb across the palm towards the little "
                   "finger without curling it"),
)


def default_hand_calibration_path() -> Path:
    base = os.environ.get("XDG_CONFIG_HOME") or os.path.join(Path.home(), ".config")
    return Path(base) / "acef" / "hand_calibration.json"


def calibrate_glove(glove: UdpJsonGlove, prompt: Callable[[str], object] = input,
                    hold_s: float = 1.0, out: str | Path | None = None) -> HandCalibration:
    """Ask for each pose (`prompt` returns when the person holds it), average the glove's
    samples over `hold_s`, save the calibration to `out` (default path) and return it."""
    samples: dict[str, list] = {}
    for name, how in POSES:
        prompt(f"{name}: {how}; press Enter while holding it")
        samples[name], last = [], None
        end = time.monotonic() + hold_s
        while time.monotonic() < end:
            sample = glove.fresh()  # a silent glove ends the calibration with its reason
            if sample is not last:
                samples[name].append(sample.fingers)
                last = sample
            time.sleep(0.002)
        if not samples[name]:
            raise GloveStaleError(f"no glove samples while holding the {name} pose")
    calibration = HandCalibration.from_samples(samples["open"], samples["fist"],
                                               samples["opposition"])
    calibration.save(out if out is not None else default_hand_calibration_path())
    return calibration


def open_glove_hand(stack: contextlib.ExitStack, spec: RobotSpec, port: int,
                    calibration: str | Path | None = None, wait_s: float = 1.0) -> GloveHand:
    """Listen for the glove on `port`, wait for its first sample, check it against the hand
    calibration and build the robot hand's retargeting: a device opened and checked before the
    leader is armed. The listener closes when `stack` unwinds."""
    if spec.hand is None:
        raise InputError(f"robot '{spec.name}' has no dexterous hand for the glove; use a robot "
                         "with a [hand] in its spec, e.g. panda-inspire")
    path = Path(calibration) if calibration is not None else default_hand_calibration_path()
    if not path.is_file():
        raise InputError(f"no hand calibration at {path}; record one with "
                         f"`acef calibrate glove --port {port}`")
    hand_calibration = HandCalibration.load(path)
    glove = stack.enter_context(UdpJsonGlove(port))
    deadline = time.monotonic() + wait_s
    while glove.latest() is None and time.monotonic() < deadline:
        time.sleep(0.005)
    sample = glove.fresh(wait_s)
    hand_calibration.check_glove({f: len(a) for f, a in sample.fingers.items()}, str(path))
    retargeter = make_retargeter(spec.hand, compile_hand(spec), hand_calibration)
    return GloveHand(glove, retargeter)
