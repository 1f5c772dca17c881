"""`acef demo`: the whole system on the built-in simulation, with a simulated operator.

With `--hand glove` it is the glove profile: a dexterous hand grasps and lifts a can
(`acef.assembly.dexterous`), over `--trials` seeded trials."""

from __future__ import annotations

import argparse
from pathlib import Path

from acef.cli.options import (
    add_feedback,
    add_hand,
    add_robot,
    add_view,
    feedback_config,
    folder_out,
    nonneg_int,
    positive,
    positive_int,
)


def register(verbs: argparse._SubParsersAction) -> None:
    from acef.assembly.demo import NOMINAL_SECONDS

    demo = verbs.add_parser(
        "demo", help="closed-loop teleoperation with a simulated operator (no hardware)")
    add_robot(demo)
    demo.add_argument("--seconds", type=positive, default=NOMINAL_SECONDS,
                      help="length of the scripted run")
    demo.add_argument("--out", type=folder_out, default="runs/demo",
                      help="folder for summary.json and demo.png")
    add_feedback(demo)
    add_hand(demo)
    demo.add_argument("--trials", type=positive_int, default=1,
                      help="with --hand glove: seeded can-lift trials to run")
    demo.add_argument("--seed", type=nonneg_int, default=0,
                      help="with --hand glove: the first seed")
    add_view(demo)
    demo.add_argument("--estimator", choices=["perturbed", "exact"], default="perturbed",
                      help="how wrong the follower's contact-force estimator is: as a real "
                           "arm's (perturbed: +10 %% mass, unmodelled friction, noise; the "
                           "default) or not at all (exact: the upper bound)")
    demo.add_argument("--save", metavar="DIR",
                      help="with --hand glove: also write DIR/glove.json (the trials and their "
                           "provenance) and DIR/glove.md (the README's table), e.g. docs/bench")
    demo.set_defaults(run=_demo)


def _demo(args: argparse.Namespace) -> int:
    from acef.assembly.demo import format_summary, run_demo

    out = Path(args.out)
    if args.hand == "glove":
        return _glove_demo(args, out)
    from acef.sim.model_error import EXACT

    summary = run_demo(args.robot, args.seconds, out, feedback_config(args), view=args.view,
                       view_host=args.view_host, view_port=args.view_port,
                       model_error=EXACT if args.estimator == "exact" else None)
    print(format_summary(summary))
    print(f"wrote {out / 'summary.json'} and {out / 'demo.png'}")
    return 0


def _glove_demo(args: argparse.Namespace, out: Path) -> int:
    import json

    from acef.assembly.dexterous import format_can_lift, run_can_lift

    summary = run_can_lift(args.robot, args.trials, args.seed, feedback_config(args))
    print(format_can_lift(summary))
    if args.save:
        from acef.experiments.bench_report import save

        name = "glove" if args.seed == 0 else f"glove-seed{args.seed}"
        options = {k: getattr(args, k) for k in ("robot", "trials", "seed", "feedback",
                                                 "cue", "velocity_term")}
        for path in save("glove", name, summary, options, args.save):
            print(f"wrote {path}")
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=2))
    print(f"wrote {out / 'summary.json'}")
    return 0
