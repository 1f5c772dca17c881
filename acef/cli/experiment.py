"""`acef experiment NAME`: the paper's experiments with simulated operators."""

from __future__ import annotations

import argparse
import importlib

from acef.cli.options import add_json, add_robot, given, print_json

EXPERIMENTS = {
    "ablation": "Table I: four velocity terms x four stability metrics",
    "stacking": "Table II: box stacking, feedback on vs off",
    "dragging": "Table II: box dragging",
    "mopping": "Table II: table mopping, both directions",
    "collection": "Table III: data collection",
    "imitation": "Table III: policies trained on demonstrations with and without feedback",
}


def register(verbs: argparse._SubParsersAction) -> None:
    experiment = verbs.add_parser(
        "experiment", help="the paper's experiments with simulated operators",
        description="; ".join(f"{k}: {v}" for k, v in EXPERIMENTS.items()))
    experiment.add_argument("name", choices=list(EXPERIMENTS))
    add_robot(experiment, default=None)
    experiment.add_argument("--trials", type=int,
                            help="simulated operators per condition (default: the experiment's)")
    experiment.add_argument("--seed", type=int, default=0)
    add_json(experiment)
    experiment.add_argument("--demos", type=int, default=10,
                            help="imitation: demonstrations per condition")
    experiment.add_argument("--paper", action="store_true",
                            help="imitation: the paper's preset, 50 demonstrations per "
                                 "condition")
    experiment.add_argument("--steps", type=int, default=5000, help="imitation: train steps")
    experiment.add_argument("--episodes", type=int, default=50,
                            help="imitation: evaluation rollouts per policy")
    experiment.add_argument("--tasks", default="lift,stack,wipe",
                            help="imitation: comma-separated tasks of Table III")
    experiment.add_argument("--config", default="cpu", help="imitation: ACT size (cpu, paper)")
    experiment.add_argument("--senses", choices=["force", "vision"], default="force",
                            help="imitation: the operator's senses, the same in both "
                                 "conditions")
    experiment.add_argument("--out", default="runs/imitation", help="imitation: work folder")
    experiment.set_defaults(run=_experiment)


def _experiment(args: argparse.Namespace) -> int:
    if args.name == "imitation":
        from acef.cli.learn import learn_package

        learn_package()  # one clear message if torch is missing
        from acef.experiments.imitation import run_imitation_experiment, wall_line

        tasks = tuple(t for t in args.tasks.split(",") if t)
        result = run_imitation_experiment(
            n_demos=args.demos, steps=args.steps, episodes=args.episodes, seed=args.seed,
            out_dir=args.out, tasks=tasks, config=args.config, senses=args.senses,
            paper=args.paper, robots=dict.fromkeys(tasks, args.robot) if args.robot else None,
        )
        if args.json:
            print_json(result)
        else:
            print(result["table"])
            for note in result["notes"]:
                print(f"- {note}")
            print(wall_line(result))
        return 0
    module = importlib.import_module(f"acef.experiments.{args.name}")
    result = getattr(module, f"run_{args.name}")(seed=args.seed,
                                                 **given(args, "trials", "robot"))
    if args.json:
        print_json(result)
    else:
        print(module.format_markdown(result))
    return 0
