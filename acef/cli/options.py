"""Options that several verbs share; their choices come from the registries, their defaults
from the library (a test holds the two equal)."""

from __future__ import annotations

import argparse
import glob
import json
import math
import os
from collections.abc import Callable
from pathlib import Path
from typing import Any

from acef.feedback.factor import VELOCITY_TERMS
from acef.feedback.spring import CUE_MODES, FeedbackConfig

DEFAULT_FEEDBACK = FeedbackConfig()
MAX_IMAGE_PX = 480  # the scenes' off-screen framebuffer is 640x480 (`acef.robots.scene`)


def _number(text: str, kind: type) -> float:
    try:
        value = kind(text)
    except ValueError:
        what = "a whole number" if kind is int else "a number"
        raise argparse.ArgumentTypeError(f"wants {what}, got '{text}'") from None
    if not math.isfinite(value):
        raise argparse.ArgumentTypeError(f"wants a finite number, got '{text}'")
    return value


def at_least(low: float, kind: type = float, unit: str = "") -> Callable[[str], Any]:
    """An argparse `type`: a finite number >= `low` (checked when the command line is read,
    so a bad value never fails after a whole episode)."""

    def parse(text: str) -> Any:
        value = _number(text, kind)
        if value < low:
            raise argparse.ArgumentTypeError(f"must be at least {low:g}{unit}, got '{text}'")
        return value

    parse.__name__ = kind.__name__
    return parse


def positive(text: str) -> float:
    """An argparse `type`: a finite number above 0 (seconds, rates, distances)."""
    value = _number(text, float)
    if value <= 0:
        raise argparse.ArgumentTypeError(f"must be a number above 0, got '{text}'")
    return value


def between(low: int, high: int, unit: str = "", why: str = "") -> Callable[[str], int]:
    """An argparse `type`: a whole number in [low, high]."""

    def parse(text: str) -> int:
        value = int(_number(text, int))
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(
                f"must be between {low} and {high}{unit}{why}, got '{text}'")
        return value

    parse.__name__ = "int"
    return parse


positive_int = at_least(1, int)  # episodes, trials, steps, threads
nonneg_int = at_least(0, int)  # numpy's generators take no negative seeds
tcp_port = between(0, 65535, why=" (0: any free port)")
udp_port = between(1, 65535)
dynamixel_id = between(0, 252, why=" (a Dynamixel ID)")
image_px = between(8, MAX_IMAGE_PX, " px")


def folder_out(text: str) -> str:
    """An argparse `type`: a folder to write into (new or existing), not a file."""
    if Path(text).exists() and not Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder: give a folder path")
    return text


def file_out(text: str) -> str:
    """An argparse `type`: a file to write, not an existing folder."""
    if Path(text).is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder: give a file path in it, e.g. "
                                         f"{Path(text) / 'out'}")
    return text


def file_in(text: str) -> str:
    """An argparse `type`: an existing file."""
    path = Path(text)
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a folder, not a file")
    if not path.is_file():
        raise argparse.ArgumentTypeError(f"no file {text}")
    return text


def serial_port(text: str) -> str:
    """An argparse `type`: `sim` or a serial device that exists (checked before any
    calibration is read, so a missing port is named as such)."""
    if text == "sim" or os.path.exists(text):
        return text
    present = ", ".join(sorted(glob.glob("/dev/ttyUSB*") + glob.glob("/dev/ttyACM*")))
    raise argparse.ArgumentTypeError(
        f"serial port {text} does not exist (USB serial devices present: {present or 'none'}"
        "); plug the device in and check it with 'acef doctor', or use sim")


def add_robot(parser: argparse.ArgumentParser, default: str | None = "panda") -> None:
    parser.add_argument("--robot", default=default,
                        help="robot name (see `acef robots`) or the path of a spec file")


def add_feedback(parser: argparse.ArgumentParser, default: str | None = "on") -> None:
    parser.add_argument("--feedback", choices=["on", "off"], default=default,
                        help="the force cue (off: the paper's 'regular' condition)")
    parser.add_argument("--cue", choices=list(CUE_MODES), default=DEFAULT_FEEDBACK.mode,
                        help="what the cue renders: observer (the follower's contact-force "
                             "estimate, the default) or paper (the tracking error through the "
                             "paper's factor and spring)")
    parser.add_argument("--velocity-term", choices=list(VELOCITY_TERMS),
                        default=DEFAULT_FEEDBACK.velocity_term,
                        help="h(v) in the paper cue's feedback factor")


def feedback_config(args: argparse.Namespace) -> FeedbackConfig:
    return FeedbackConfig(enabled=args.feedback == "on", velocity_term=args.velocity_term,
                          mode=args.cue)


def add_hand(parser: argparse.ArgumentParser) -> None:
    from acef.assembly.builder import HAND_INPUTS

    parser.add_argument("--hand", choices=HAND_INPUTS, default=HAND_INPUTS[0],
                        help="what drives the end effector: the trigger (one closure value) or "
                             "the glove (a dexterous hand's fingers; needs a robot with a hand)")


def add_imu_kind(parser: argparse.ArgumentParser) -> None:
    from acef.devices.imu import READERS

    parser.add_argument("--imu-kind", choices=sorted(READERS), help="the wrist IMU's protocol")


def add_slow_usb(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--accept-slow-usb", action="store_true",
        help="run on a USB adapter whose latency timer is above 1 ms (refused by default: "
             "it caps the loop near 60 Hz), with a warning")


def add_json(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--json", action="store_true", help="print JSON")


def given(args: argparse.Namespace, *names: str) -> dict[str, Any]:
    """The named options the user gave (None means "the library's default")."""
    return {n: getattr(args, n) for n in names if getattr(args, n) is not None}


def print_json(value: object) -> None:
    print(json.dumps(value, indent=2, default=str))


def add_view(parser: argparse.ArgumentParser) -> None:
    from acef.view import VIEWS
    from acef.view.web import LOOPBACK

    parser.add_argument(
        "--view", choices=VIEWS, default="auto",
        help="a live view of the robot: web (a browser page), native (a window), none; auto: "
             "where a person operates, native on a display and web without one, else none")
    parser.add_argument("--view-host", default=LOOPBACK,
                        help="where the web view listens (default loopback only; it has no "
                             "authentication: expose it with e.g. 0.0.0.0 at your own risk)")
    parser.add_argument("--view-port", type=tcp_port, default=0,
                        help="the web view's port (default: the first free one from 8080)")


def add_input(parser: argparse.ArgumentParser) -> None:
    """`--input` and the task a leader-less person works on (`--task`, `--task-option`)."""
    from acef.inputs import INPUTS
    from acef.sim.tasks import TASKS

    parser.add_argument(
        "--input", choices=INPUTS, default="leader",
        help="what moves the robot: the leader arm (haptics), or without one the keyboard in "
             "this terminal or a SpaceMouse (the force cue is shown, not felt)")
    if not any(a.dest == "task" for a in parser._actions):
        parser.add_argument("--task", choices=sorted(TASKS),
                            help="with --input keyboard|spacemouse: a task's scene")
    parser.add_argument("--task-option", action="append", default=[], metavar="KEY=VALUE",
                        help="a task parameter, e.g. lights_on=false for box_dragging")


def task_options(args: argparse.Namespace) -> dict[str, Any]:
    """`--task-option KEY=VALUE` pairs, checked against the task's parameters before anything
    runs; values read as JSON where they parse (false, 0.5, [0.1, 0.2])."""
    import inspect

    from acef.errors import InputError
    from acef.sim.tasks import TASKS

    if args.task_option and not args.task:
        raise InputError("--task-option sets a parameter of a task: add --task T")
    if not args.task_option:
        return {}
    parameters = {name: p.default for name, p in
                  inspect.signature(TASKS[args.task]).parameters.items() if name != "layout"}
    options: dict[str, Any] = {}
    for item in args.task_option:
        key, sep, text = item.partition("=")
        if not sep or not key:
            raise InputError(f"--task-option wants KEY=VALUE, got '{item}'")
        if key not in parameters:
            raise InputError(f"--task-option {key}: {args.task} has no option '{key}'; its "
                             f"options: {', '.join(parameters)}")
        try:
            value = json.loads(text)
        except ValueError:
            value = text
        default = parameters[key]
        if default is not None and not _same_kind(value, default):
            raise InputError(f"--task-option {key}={text}: wants a value like "
                             f"{json.dumps(default)} (the default)")
        options[key] = tuple(value) if isinstance(default, tuple) else value
    return options


def _same_kind(value: object, default: object) -> bool:
    """Whether a parsed option value fits the parameter its default shows (bool, number,
    text, or a list of numbers as long as the default)."""
    if isinstance(default, bool) or isinstance(value, bool):
        return isinstance(value, bool) and isinstance(default, bool)
    if isinstance(default, int | float):
        return isinstance(value, int | float) and math.isfinite(value) and (
            isinstance(default, float) or isinstance(value, int))
    if isinstance(default, tuple):
        return (isinstance(value, list) and len(value) == len(default)
                and all(_same_kind(v, d) for v, d in zip(value, default, strict=True)))
    return isinstance(value, type(default))
