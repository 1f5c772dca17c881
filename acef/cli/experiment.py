"""`acef experiment NAME`: the paper's experiments with simulated operators; `report`."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from acef.cli.options import add_json, add_robot, given, print_json
from acef.experiments import DEFAULT_TRIALS, PAPER_TRIALS

EXPERIMENTS = {
    "ablation": "Table I: four velocity terms x four stability metrics",
    "stacking": "Table II: box stacking, device x feedback",
    "dragging": "Table II: box dragging, device x feedback x lights",
    "mopping": "Table II: table mopping, device x feedback x direction",
    "collection": "Table III: data collection, feedback on vs off",
    "imitation": "Table III: policies trained on demonstrations with and without feedback",
    "report": "the README's experiment table, from the results saved with --results",
}


def register(verbs: argparse._SubParsersAction) -> None:
    experiment = verbs.add_parser(
        "experiment", help="the paper's experiments with simulated operators",
        description="; ".join(f"{k}: {v}" for k, v in EXPERIMENTS.items()))
    experiment.add_argument("name", choices=list(EXPERIMENTS))
    add_robot(experiment, default=None)
    size = experiment.add_mutually_exclusive_group()
    size.add_argument("--trials", type=int, default=DEFAULT_TRIALS,
                      help="paired trials per condition")
    size.add_argument("--paper", action="store_true",
                      help=f"the paper-sized run: {PAPER_TRIALS} trials per condition "
                           "(imitation: the paper's 50 demonstrations per condition)")
    experiment.add_argument("--seed", type=int, default=0)
    experiment.add_argument("--jobs", type=int, default=1,
                            help="trials run in this many processes (results do not change)")
    experiment.add_argument("--max-seconds", type=float,
                            help="cap on each trial (simulated s; default: the experiment's)")
    experiment.add_argument("--results",
                            help="write NAME.json (every trial), NAME.md and NAME.png here; "
                                 "for `report`: where to read them")
    experiment.add_argument("--readme", help="report, imitation (with --results): put the "
                                             "table into this README")
    add_json(experiment)
    experiment.add_argument("--demos", type=int, default=10,
                            help="imitation: demonstrations per condition")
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
    from acef.errors import InputError

    if args.name == "imitation":
        if args.readme and not args.results:  # an hours-long run, then nothing written
            raise InputError("--readme needs --results DIR (where the rows are saved, then "
                             "put into the README): add e.g. --results docs/experiments")
        from acef.cli.learn import learn_package

        learn_package()  # one clear message if torch is missing
        from acef.experiments.imitation import run_imitation_experiment
        from acef.experiments.imitation_results import wall_line

        tasks = tuple(t for t in args.tasks.split(",") if t)
        result = run_imitation_experiment(
            n_demos=args.demos, steps=args.steps, episodes=args.episodes, seed=args.seed,
            out_dir=args.out, tasks=tasks, config=args.config, senses=args.senses,
            paper=args.paper, robots=dict.fromkeys(tasks, args.robot) if args.robot else None,
        )
        if args.results:
            _save_imitation(result, args.results, args.readme)
        if args.json:
            print_json(result)
        else:
            print(result["table"])
            for note in result["notes"]:
                print(f"- {note}")
            print(wall_line(result))
        return 0
    if args.name == "report":
        return _report(args)
    if args.trials < 1 or args.jobs < 1:
        raise InputError("--trials and --jobs must be at least 1")
    module = importlib.import_module(f"acef.experiments.{args.name}")
    options = given(args, "robot")
    if args.name != "ablation":  # the ablation runs one scripted session per trial
        options.update(given(args, "max_seconds"), jobs=args.jobs)
    result = getattr(module, f"run_{args.name}")(
        trials=PAPER_TRIALS if args.paper else args.trials, seed=args.seed, **options)
    text = module.format_markdown(result)
    if args.results:
        import sys

        from acef.experiments.report import save

        for path in save(result, text, args.results):
            print(f"wrote {path}", file=sys.stderr)
    if args.json:
        print_json(result)
    else:
        print(text)
    return 0


def _save_imitation(result: dict, folder: str, readme: str | None) -> None:
    import sys

    from acef.experiments.imitation_results import save_results

    json_file, markdown = save_results(result, folder)
    print(f"wrote {json_file}\nwrote {markdown}", file=sys.stderr)
    if readme:
        _put_imitation_section(markdown, readme)
        print(f"updated {readme}", file=sys.stderr)


def _put_imitation_section(markdown: Path, readme: str) -> None:
    from acef.experiments.report import update_readme

    update_readme(readme, markdown.read_text("utf-8").rstrip("\n"), section="imitation")


def _report(args: argparse.Namespace) -> int:
    from acef.errors import InputError
    from acef.experiments.imitation_results import write_markdown
    from acef.experiments.report import load, readme_table, update_readme

    if not args.results:
        raise InputError("acef experiment report needs --results DIR (where the runs were "
                         "saved with e.g. `acef experiment stacking --results DIR`)")
    table = readme_table(load(args.results), args.results)
    markdown = write_markdown(args.results)  # the imitation section, where it was saved
    if args.readme:
        update_readme(args.readme, table)
        if markdown is not None:
            _put_imitation_section(markdown, args.readme)
        print(f"updated {args.readme}")
    else:
        print(table if markdown is None else f"{table}\n\n{markdown.read_text('utf-8')}")
    return 0
