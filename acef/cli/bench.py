"""`acef bench WHAT`: the speed of a part, as medians and ratios."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from acef.cli.options import add_json, print_json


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
    from acef.devices.dynamixel.bench import run_bus_bench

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
    from acef.sim.demo import format_summary, run_demo

    summary = run_demo(args.robot or "panda", args.seconds)
    if args.json:
        print_json({"robot": summary["robot"], "stages": summary["stages"],
                    "loop": summary["loop"], "realtime_factor": summary["realtime_factor"]})
        return 0
    print(format_summary(summary))
    for name, value in summary["stages"].items():
        print(f"  {name:<9} median {value['median_us']:7.1f} µs  p99 {value['p99_us']:7.1f} µs")
    return 0


def _link(args: argparse.Namespace) -> int:
    from acef.sim.link_bench import format_link_bench, run_link_bench

    result = run_link_bench(args.robot or "panda", seconds=args.seconds)
    if args.json:
        print_json(result)
    else:
        print(format_link_bench(result))
    return 0


BENCHES: dict[str, tuple[str, Callable[[argparse.Namespace], int]]] = {
    "ik": ("augmented IK vs plain mink", _ik),
    "bus": ("Dynamixel loop rate through the emulator", _bus),
    "tick": ("the teleop loop's stages on the demo", _tick),
    "link": ("the leader-robot link on loopback: round trip, rate, cue onset vs in-process",
             _link),
}
