"""`acef bench WHAT`: the speed of a part, as medians and ratios."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from acef.cli.options import add_hand, add_json, print_json


def register(verbs: argparse._SubParsersAction) -> None:
    bench = verbs.add_parser("bench", help="measure the speed of a part")
    bench.add_argument("what", choices=list(BENCHES),
                       help="; ".join(f"{k}: {doc}" for k, (doc, _) in BENCHES.items()))
    bench.add_argument("--robot", help="one robot (name or spec file); default: all (ik)")
    bench.add_argument("--seconds", type=float, default=10.0, help="length of the run")
    bench.add_argument("--baud", type=int, default=4_000_000, help="bus: baud rate")
    bench.add_argument("--motors", type=int, default=3, help="bus: number of motors")
    bench.add_argument("--latency-ms", type=float, default=1.0,
                       help="bus: emulated USB latency timer (1 ms: a tuned FTDI adapter)")
    bench.add_argument("--emulator", choices=["thread", "process"], default="thread",
                       help="bus: run the emulator in a thread or its own process")
    bench.add_argument("--demos", type=int, default=50, help="learn: Lift demonstrations")
    bench.add_argument("--target", type=float, default=0.8,
                       help="learn: the success rate that ends the run")
    bench.add_argument("--eval-every", type=int, default=2000,
                       help="learn: training steps between evaluations")
    bench.add_argument("--eval-episodes", type=int, default=10,
                       help="learn: rollouts per evaluation")
    bench.add_argument("--max-steps", type=int, default=30000, help="learn: give up here")
    bench.add_argument("--out", default="runs/bench_learn",
                       help="learn: work folder (its demonstrations are reused)")
    add_hand(bench)
    bench.add_argument("--rounds", type=int, default=1,
                       help="view: how many times each condition runs (interleaved)")
    bench.add_argument("--study", action="store_true",
                       help="feedback: the parameter study (minutes) instead of one evaluation")
    bench.add_argument("--busy-helpers", action="store_true",
                       help="stalls: keep every other CPU busy meanwhile, as a renderer does")
    add_json(bench)
    bench.set_defaults(run=lambda args: BENCHES[args.what][1](args))


def _ik(args: argparse.Namespace) -> int:
    from acef.ik.bench import bench_ik, format_table

    rows = bench_ik([args.robot] if args.robot else None, seconds=args.seconds)
    if args.json:
        print_json(rows)
    else:
        print(format_table(rows))
    return 0


def _bus(args: argparse.Namespace) -> int:
    from acef.emulators.bus_bench import run_bus_bench

    result = run_bus_bench(seconds=args.seconds, baud=args.baud, motors=args.motors,
                           latency_ms=args.latency_ms, emulator=args.emulator)
    if args.json:
        print_json(result)
        return 0
    print(
        f"{result['motors']} emulated XM430s at {result['baud']} baud, latency timer "
        f"{args.latency_ms:g} ms ({args.emulator}): loop {result['loop_hz_median']:.0f} Hz "
        f"median, p99 {result['loop_us_p99']:.0f} µs; wire limit "
        f"{result['wire_limit_hz']:.0f} Hz ({100 * result['fraction_of_wire_limit']:.0f} "
        f"%); bytes alone {result['byte_limit_hz']:.0f} Hz"
    )
    return 0


def _tick(args: argparse.Namespace) -> int:
    from acef.assembly.demo import format_summary, run_demo

    summary = run_demo(args.robot or "panda", args.seconds, hand_input=args.hand)
    if args.json:
        print_json({"robot": summary["robot"], "stages": summary["stages"],
                    "loop": summary["loop"], "realtime_factor": summary["realtime_factor"]})
        return 0
    print(format_summary(summary))
    for name, value in summary["stages"].items():
        print(f"  {name:<9} median {value['median_us']:7.1f} µs  p99 {value['p99_us']:7.1f} µs")
    return 0


def _stalls(args: argparse.Namespace) -> int:
    from acef.teleop.stalls import format_stalls, measure_stalls

    result = measure_stalls(args.seconds, busy_helpers=args.busy_helpers)
    print_json(result) if args.json else print(format_stalls(result))
    return 0


def _link(args: argparse.Namespace) -> int:
    from acef.assembly.link_bench import format_link_bench, run_link_bench

    result = run_link_bench(args.robot or "panda", seconds=args.seconds)
    if args.json:
        print_json(result)
    else:
        print(format_link_bench(result))
    return 0


def _learn(args: argparse.Namespace) -> int:
    from acef.cli.learn import learn_package

    learn_package()  # one clear message if torch is missing
    from acef.learn.bench import bench_learn

    result = bench_learn(demos=args.demos, target=args.target, eval_every=args.eval_every,
                         eval_episodes=args.eval_episodes, max_steps=args.max_steps,
                         out_dir=args.out)
    if args.json:
        print_json(result)
        return 0
    print(f"ACT ({result['inputs']}) on {result['demos']} {result['task']} demonstrations: "
          f"{result['samples_per_s']:.0f} samples/s")
    if result["reached_target"]:
        print(f"{100 * result['target']:.0f} % success after {result['steps_to_target']} steps"
              f", {result['seconds_to_target']:.0f} s ({result['train_seconds_to_target']:.0f}"
              " s training)")
    else:
        print(f"target {100 * result['target']:.0f} % not reached in {args.max_steps} steps")
    return 0


def _view(args: argparse.Namespace) -> int:
    from acef.assembly.view_bench import bench_view, format_rows

    rows = bench_view(args.seconds, args.robot or "panda", args.rounds)
    print_json(rows) if args.json else print(format_rows(rows))
def _feedback(args: argparse.Namespace) -> int:
    from acef.assembly.cue import CueSetup, format_cue, format_targets
    from acef.experiments import cue_study

    setup = CueSetup(args.robot or "panda")
    if args.study:
        study = cue_study.run_study(setup.robot, setup)
        print_json(study) if args.json else print(cue_study.format_markdown(study))
        return 0
    result = cue_study.evaluate(setup, ceiling=True, demo_seconds=args.seconds)
    if args.json:
        print_json(result)
        return 0
    print(f"force cue on {setup.robot}: " + ", ".join(
        f"{k}={v}" for k, v in result["setup"]["feedback"].items()))
    for name in ("demo", "press_hold_release"):
        report = result[name]
        print(f"{name}:")
        print("\n".join(format_cue(report, result["payloads"] if name == "demo" else None)))
        print(f"  passivity observer: min energy {report['passivity']['min_energy_J']:.2g} J")
        print(format_targets(result["targets"][name]))
    stage = result["demo"]["stages"]["feedback"]
    print(f"feedback stage: median {stage['median_us']:.1f} µs, p99 {stage['p99_us']:.1f} µs")
    return 0


def _real_cue(args: argparse.Namespace) -> int:
    from acef.assembly.real_cue import SOURCES, format_row, measure
    from acef.errors import InputError

    robots = [args.robot] if args.robot else ["xarm7", "ur5e", "panda"]
    unknown = [r for r in robots if r not in SOURCES]
    if unknown:
        raise InputError(f"no emulated real robot {unknown[0]!r} for bench real-cue; valid: "
                         f"{', '.join(SOURCES)}")
    rows = []
    for robot in robots:
        for source in SOURCES[robot]:
            rows.append(measure(robot, source))
            if not args.json:
                print(format_row(rows[-1]), flush=True)
    if args.json:
        print_json(rows)
    return 0


BENCHES: dict[str, tuple[str, Callable[[argparse.Namespace], int]]] = {
    "ik": ("augmented IK vs plain mink", _ik),
    "bus": ("Dynamixel loop rate through the emulator", _bus),
    "tick": ("the teleop loop's stages on the demo", _tick),
    "learn": ("ACT training throughput and time to the target Lift success from pixels",
              _learn),
    "view": ("missed deadlines without and with the live view (and a browser)", _view),
    "real-cue": ("the force cue through a real robot's adapter on its emulator vs the "
                 "physics (touch plan, real time; --robot xarm7|ur5e|panda)", _real_cue),
    "feedback": ("the force cue on the demo, press-hold-release and payloads (--study: "
                 "the parameter study)", _feedback),
    "link": ("the leader-robot link on loopback: round trip, rate, cue onset vs in-process",
             _link),
    "stalls": ("how often this machine stalls a busy thread on the loop's CPU: the floor "
               "under missed deadlines", _stalls),
}
