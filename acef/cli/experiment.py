"""`acef experiment NAME`: the paper's experiments with simulated operators; `report`."""

from __future__ import annotations

import argparse
import importlib
from pathlib import Path

from acef.cli.options import (
    add_json,
    add_robot,
    file_in,
    folder_out,
    given,
    nonneg_int,
    positive,
    positive_int,
    print_json,
)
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
    names = experiment.add_subparsers(dest="name", required=True, metavar="NAME")
    for name, doc in EXPERIMENTS.items():
        parser = names.add_parser(name, help=doc, description=doc)
        if name == "report":
            _report_options(parser)
        elif name == "imitation":
            _imitation_options(parser)
        else:
            _design_options(parser, trials_only=name == "ablation")
        parser.set_defaults(run=_experiment)


def _size(parser: argparse.ArgumentParser, paper: str) -> argparse._MutuallyExclusiveGroup:
    size = parser.add_mutually_exclusive_group()
    size.add_argument("--paper", action="store_true", help=paper)
    return size


def _design_options(parser: argparse.ArgumentParser, trials_only: bool) -> None:
    """A device x feedback design (Tables I-III) on paired seeds."""
    add_robot(parser, default=None)
    _size(parser, f"the paper-sized run: {PAPER_TRIALS} trials per condition").add_argument(
        "--trials", type=positive_int, default=DEFAULT_TRIALS, help="paired trials per condition")
    parser.add_argument("--seed", type=nonneg_int, default=0)
    if not trials_only:  # the ablation runs one scripted session per trial
        parser.add_argument("--jobs", type=positive_int, default=1,
                            help="trials run in this many processes (results do not change)")
        parser.add_argument("--max-seconds", type=positive,
                            help="cap on each trial (simulated s; default: the experiment's)")
    parser.add_argument("--results", type=folder_out,
                        help="write NAME.json (every trial), NAME.md and NAME.png here")
    add_json(parser)


def _imitation_options(parser: argparse.ArgumentParser) -> None:
    add_robot(parser, default=None)
    _size(parser, "the paper's 50 demonstrations per condition").add_argument(
        "--demos", type=positive_int, default=10, help="demonstrations per condition")
    parser.add_argument("--seed", type=nonneg_int, default=0)
    parser.add_argument("--steps", type=positive_int, default=5000, help="train steps")
    parser.add_argument("--episodes", type=positive_int, default=50,
                        help="evaluation rollouts per policy")
    parser.add_argument("--tasks", type=_tasks, default="lift,stack,wipe",
                        help="comma-separated tasks of Table III")
    parser.add_argument("--config", choices=["cpu", "paper", "tiny"], default="cpu",
                        help="ACT size (tiny: tests)")
    parser.add_argument("--senses", choices=["force", "vision"], default="force",
                        help="the operator's senses, the same in both conditions")
    parser.add_argument("--out", type=folder_out, default="runs/imitation",
                        help="work folder")
    parser.add_argument("--results", type=folder_out,
                        help="merge the tasks run into DIR/imitation.{json,md}")
    parser.add_argument("--readme", type=file_in,
                        help="with --results: put the table into this README")
    add_json(parser)


def _report_options(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--results", help="where the runs were saved (their --results)")
    parser.add_argument("--readme", type=file_in, help="put the table into this README")


def _tasks(text: str) -> str:
    """An argparse `type`: comma-separated Table III tasks."""
    from acef.experiments.imitation_results import PAPER

    unknown = [t for t in text.split(",") if t not in PAPER]
    if unknown or not text:
        raise argparse.ArgumentTypeError(f"no Table III task {unknown or repr(text)}; valid: "
                                         f"{', '.join(PAPER)} (comma-separated)")
    return text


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
