"""`acef bench WHAT`: the speed of a part, as medians and ratios.

One subcommand per bench, each with only its own options, every value checked as it is
parsed (one line, exit 2). `--save DIR` writes `DIR/NAME.json` (the figures and their
provenance) and `DIR/NAME.md` (the README's table); `acef bench report` regenerates the
README's figure sections from those files (`acef.experiments.bench_report`).
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Callable
from typing import Any

from acef.cli.options import (
    add_hand,
    add_json,
    at_least,
    folder_out,
    positive,
    positive_int,
    print_json,
)

SECONDS = at_least(0.1, unit=" s (shorter runs hold too few samples to time)")
COUNT = positive_int


def _fraction(text: str) -> float:
    value = positive(text)
    if value > 1.0:
        raise argparse.ArgumentTypeError(f"is a success rate in (0, 1], got {text!r}; e.g. 0.8")
    return value


def register(verbs: argparse._SubParsersAction) -> None:
    bench = verbs.add_parser("bench", help="measure the speed of a part")
    which = bench.add_subparsers(dest="what", required=True, metavar="WHAT")
    for name, (doc, run, options) in BENCHES.items():
        parser = which.add_parser(name, help=doc, description=doc)
        options(parser)
        own = [a.dest for a in parser._actions if a.dest != "help"]
        add_json(parser)
        parser.add_argument("--save", metavar="DIR", type=folder_out,
                            help="also write DIR/NAME.json (figures + provenance) and "
                                 "DIR/NAME.md (the README's table), e.g. docs/bench")
        parser.set_defaults(run=_saving(name, run, own))
    report = which.add_parser("report", help=REPORT_DOC, description=REPORT_DOC)
    report.add_argument("--results", type=folder_out, default="docs/bench",
                        help="where the benches saved their results (--save DIR)")
    report.add_argument("--readme", default="README.md",
                        help="the README whose bench-NAME sections are regenerated")
    report.set_defaults(run=_report)


REPORT_DOC = "regenerate the README's bench-NAME sections from the saved DIR/NAME.json"


def _saving(bench: str, run: Callable[[argparse.Namespace], tuple[str, Any, str]],
            own: list[str]) -> Callable[[argparse.Namespace], int]:
    """Run a bench; print its text (or JSON); with --save, keep the result with provenance
    and the values of the bench's own options (`own`)."""

    def go(args: argparse.Namespace) -> int:
        name, result, text = run(args)
        print_json(result) if args.json else print(text)
        if args.save:
            from acef.experiments.bench_report import save

            for path in save(bench, name, result, {k: getattr(args, k) for k in own},
                             args.save):
                print(f"wrote {path}", file=sys.stderr)
        return 0

    return go


def _report(args: argparse.Namespace) -> int:
    from acef.experiments.bench_report import rebuild

    names = rebuild(args.results, args.readme)
    print(f"updated {args.readme}: {', '.join(f'bench-{n}' for n in names)}")
    return 0


def _robot(parser: argparse.ArgumentParser, default: str, what: str = "") -> None:
    parser.add_argument("--robot", default=default,
                        help=f"robot name or spec file{what} (default {default})")


def _seconds(parser: argparse.ArgumentParser, default: float, what: str) -> None:
    parser.add_argument("--seconds", type=SECONDS, default=default,
                        help=f"{what} (default {default:g})")


def _ik_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--robot", help="one robot (name or spec file); default: all")
    _seconds(p, 10.0, "length of the trajectory per robot, s")


def _ik(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.ik.bench import bench_ik, format_table

    rows = bench_ik([args.robot] if args.robot else None, seconds=args.seconds)
    return "ik", rows, format_table(rows)


def _bus_options(p: argparse.ArgumentParser) -> None:
    _seconds(p, 10.0, "length of the run, s")
    p.add_argument("--baud", type=COUNT, default=4_000_000, help="baud rate")
    p.add_argument("--motors", type=COUNT, default=3, help="number of motors")
    p.add_argument("--latency-ms", type=at_least(0.0, unit=" ms"), default=1.0,
                   help="emulated USB latency timer (1 ms: a tuned FTDI adapter)")
    p.add_argument("--emulator", choices=["thread", "process"], default="thread",
                   help="run the emulator in a thread or its own process")


def _bus(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.emulators.bus_bench import run_bus_bench
    from acef.experiments.bench_report import bus_text

    result = run_bus_bench(seconds=args.seconds, baud=args.baud, motors=args.motors,
                           latency_ms=args.latency_ms, emulator=args.emulator)
    return "bus", result, bus_text(result)


def _tick_options(p: argparse.ArgumentParser) -> None:
    _robot(p, "panda")
    _seconds(p, 10.0, "simulated length of the demo, s")
    add_hand(p)
    p.add_argument("--floor-seconds", type=SECONDS, default=5.0,
                   help="how long the machine's stall floor is measured on the loop's CPU "
                        "just before and just after the loop, s each (default 5)")


def _tick(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.assembly.demo import format_summary, run_demo
    from acef.processes import LoopCpu
    from acef.teleop.stalls import StallFloor, floor_line

    with StallFloor(args.floor_seconds) as floor, LoopCpu():
        summary = run_demo(args.robot, args.seconds, hand_input=args.hand)
    tick = summary["stages"]["tick"]
    figure = floor.figure(summary["loop"], tick["median_us"],
                          summary["loop"]["ticks"] * tick["mean_us"] * 1e-6)
    result = {"robot": summary["robot"], "hand": args.hand, "stages": summary["stages"],
              "loop": summary["loop"], "realtime_factor": summary["realtime_factor"],
              "floor": figure}
    lines = [format_summary(summary), floor_line(figure)] + [
        f"  {name:<9} median {v['median_us']:7.1f} µs  p99 {v['p99_us']:7.1f} µs"
        for name, v in summary["stages"].items()]
    suffix = "" if (args.robot, args.hand) == ("panda", "trigger") else \
        f"-{args.robot}" + ("-glove" if args.hand == "glove" else "")
    return f"tick{suffix}", result, "\n".join(lines)


def _stalls_options(p: argparse.ArgumentParser) -> None:
    _seconds(p, 10.0, "how long the busy thread reads the clock, s")
    p.add_argument("--busy-helpers", action="store_true",
                   help="keep every other CPU busy meanwhile, as a renderer does")


def _stalls(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.teleop.stalls import format_stalls, measure_stalls

    result = measure_stalls(args.seconds, busy_helpers=args.busy_helpers)
    return "stalls-busy" if args.busy_helpers else "stalls", result, format_stalls(result)


def _link_options(p: argparse.ArgumentParser) -> None:
    _robot(p, "panda")
    _seconds(p, 10.0, "length of each phase, s")


def _link(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.assembly.link_bench import format_link_bench, run_link_bench

    result = run_link_bench(args.robot, seconds=args.seconds)
    return "link", result, format_link_bench(result)


def _learn_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--demos", type=COUNT, default=50, help="Lift demonstrations")
    p.add_argument("--target", type=_fraction, default=0.8,
                   help="the success rate that ends the run")
    p.add_argument("--eval-every", type=COUNT, default=2000,
                   help="training steps between evaluations")
    p.add_argument("--eval-episodes", type=COUNT, default=10, help="rollouts per evaluation")
    p.add_argument("--max-steps", type=COUNT, default=30000, help="give up here")
    p.add_argument("--out", default="runs/bench_learn",
                   help="work folder (its demonstrations are reused)")


def _learn(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.cli.learn import learn_package

    learn_package()  # one clear message if torch is missing
    from acef.experiments.bench_report import learn_text
    from acef.learn.bench import bench_learn

    result = bench_learn(demos=args.demos, target=args.target, eval_every=args.eval_every,
                         eval_episodes=args.eval_episodes, max_steps=args.max_steps,
                         out_dir=args.out)
    return "learn-run", result, learn_text(result)


def _view_options(p: argparse.ArgumentParser) -> None:
    _robot(p, "panda")
    _seconds(p, 10.0, "length of each run, s")
    p.add_argument("--rounds", type=COUNT, default=1,
                   help="how many times each condition runs (interleaved)")


def _view(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.assembly.view_bench import bench_view, format_rows

    rows = bench_view(args.seconds, args.robot, args.rounds)
    return "view", rows, format_rows(rows)


def _feedback_options(p: argparse.ArgumentParser) -> None:
    from acef.experiments.cue_study import DEMO_SECONDS

    _robot(p, "panda")
    _seconds(p, DEMO_SECONDS, "length of the demo scenario, s")
    p.add_argument("--study", action="store_true",
                   help="the parameter study (15-30 min) instead of one evaluation")


def _feedback(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.assembly.cue import CueSetup
    from acef.errors import InputError
    from acef.experiments import cue_study
    from acef.feedback.spring import FeedbackConfig

    setup = CueSetup(args.robot)
    if args.study:  # the paper cue's parameters: the study runs that mode
        setup = CueSetup(args.robot, feedback=FeedbackConfig(mode="paper"))
        if args.save:
            raise InputError("--save keeps one evaluation, not the study; drop --study or "
                             "--save")
        study = cue_study.run_study(setup.robot, setup)
        return "feedback-study", study, cue_study.format_markdown(study)
    result = cue_study.compare(setup, demo_seconds=args.seconds)
    stages = {label: v["demo"]["stages"]["feedback"]["median_us"]
              for label, v in result["variants"].items()}
    text = cue_study.compare_markdown(result) + "\nfeedback stage, median: " + ", ".join(
        f"{label.split(' (')[0]} {us:.1f} µs" for label, us in stages.items())
    return "feedback", result, text


def _real_cue_options(p: argparse.ArgumentParser) -> None:
    from acef.assembly.real_cue import SOURCES

    p.add_argument("--robot", choices=list(SOURCES),
                   help="one emulated real robot; default: all of them")


def _real_cue(args: argparse.Namespace) -> tuple[str, Any, str]:
    from acef.assembly.real_cue import SOURCES, format_row, measure

    robots = [args.robot] if args.robot else list(SOURCES)
    rows = []
    for robot in robots:
        for source in SOURCES[robot]:
            rows.append(measure(robot, source))
            if not args.json:
                print(format_row(rows[-1]), flush=True)
    name = "real-cue" if args.robot is None else f"real-cue-{args.robot}"
    return name, rows, f"{len(rows)} runs"


Bench = tuple[str, Callable[[argparse.Namespace], tuple[str, Any, str]],
              Callable[[argparse.ArgumentParser], None]]
BENCHES: dict[str, Bench] = {
    "ik": ("augmented IK vs plain mink", _ik, _ik_options),
    "bus": ("Dynamixel loop rate through the emulator", _bus, _bus_options),
    "tick": ("the teleop loop's stages on the demo, its missed deadlines beside the "
             "machine's stall floor measured just before and after", _tick, _tick_options),
    "learn": ("ACT training throughput and time to the target Lift success from pixels",
              _learn, _learn_options),
    "view": ("missed deadlines without and with the live view (and a browser)", _view,
             _view_options),
    "real-cue": ("the force cue through a real robot's adapter on its emulator vs the "
                 "physics (touch plan, real time)", _real_cue, _real_cue_options),
    "feedback": ("the force cue's modes side by side (observer, its exact-model upper bound, "
                 "the paper's) and what they must beat, on the demo, press-hold-release and "
                 "payloads (--study: the paper cue's parameter study)", _feedback,
                 _feedback_options),
    "link": ("the leader-robot link on loopback: round trip, rate, cue onset vs in-process",
             _link, _link_options),
    "stalls": ("how often this machine stalls a busy thread on the loop's CPU: the floor "
               "under missed deadlines", _stalls, _stalls_options),
}
