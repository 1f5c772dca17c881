"""Options that several verbs share; their choices come from the registries, their defaults
from the library (a test holds the two equal)."""

from __future__ import annotations

import argparse
import json
from typing import Any

from acef.feedback.factor import VELOCITY_TERMS
from acef.feedback.spring import FeedbackConfig

DEFAULT_FEEDBACK = FeedbackConfig()


def add_robot(parser: argparse.ArgumentParser, default: str | None = "panda") -> None:
    parser.add_argument("--robot", default=default,
                        help="robot name (see `acef robots`) or the path of a spec file")


def add_feedback(parser: argparse.ArgumentParser, default: str | None = "on") -> None:
    parser.add_argument("--feedback", choices=["on", "off"], default=default,
                        help="the force cue (off: the paper's 'regular' condition)")
    parser.add_argument("--velocity-term", choices=list(VELOCITY_TERMS),
                        default=DEFAULT_FEEDBACK.velocity_term,
                        help="h(v) in the feedback factor")


def feedback_config(args: argparse.Namespace) -> FeedbackConfig:
    return FeedbackConfig(enabled=args.feedback == "on", velocity_term=args.velocity_term)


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
    parser.add_argument("--view-port", type=int, default=0,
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
    """`--task-option KEY=VALUE` pairs; values read as JSON where they parse (false, 0.5)."""
    from acef.errors import InputError

    options: dict[str, Any] = {}
    for item in args.task_option:
        key, sep, value = item.partition("=")
        if not sep or not key:
            raise InputError(f"--task-option wants KEY=VALUE, got '{item}'")
        try:
            options[key] = json.loads(value)
        except ValueError:
            options[key] = value
    return options
