"""`acef demo`: the whole system on the built-in simulation, with a simulated operator."""

from __future__ import annotations

import argparse
from pathlib import Path

from acef.cli.options import add_feedback, add_robot, add_view, feedback_config


def register(verbs: argparse._SubParsersAction) -> None:
    from acef.sim.demo import NOMINAL_SECONDS

    demo = verbs.add_parser(
        "demo", help="closed-loop teleoperation with a simulated operator (no hardware)")
    add_robot(demo)
    demo.add_argument("--seconds", type=float, default=NOMINAL_SECONDS,
                      help="length of the scripted run")
    demo.add_argument("--out", default="runs/demo", help="folder for summary.json and demo.png")
    add_feedback(demo)
    add_view(demo)
    demo.set_defaults(run=_demo)


def _demo(args: argparse.Namespace) -> int:
    from acef.sim.demo import format_summary, run_demo

    out = Path(args.out)
    summary = run_demo(args.robot, args.seconds, out, feedback_config(args), view=args.view,
                       view_host=args.view_host, view_port=args.view_port)
    print(format_summary(summary))
    print(f"wrote {out / 'summary.json'} and {out / 'demo.png'}")
    return 0
