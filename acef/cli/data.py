"""`acef record`, `acef dataset`, `acef export`, `acef replay`: demonstrations and their data."""

from __future__ import annotations

import argparse
import os
import sys

from acef.cli.options import (
    add_feedback,
    add_hand,
    add_imu_kind,
    add_input,
    add_json,
    add_robot,
    add_slow_usb,
    add_view,
    print_json,
    task_options,
)


def register(verbs: argparse._SubParsersAction) -> None:
    from acef.record.session import OPERATORS
    from acef.sim.tasks import TASKS

    record = verbs.add_parser(
        "record", help="record demonstrations: a simulated operator solving the task through "
                       "the leader (default), or a person on the real leader (--leader)")
    record.add_argument("--task", choices=sorted(TASKS),
                        help="a task of the suite (default: the demo scene)")
    add_robot(record)
    record.add_argument("--episodes", type=int, default=1,
                        help="episodes to record (with --successes: at most this many)")
    record.add_argument("--successes", type=int,
                        help="stop once this many episodes succeeded")
    record.add_argument("--operator", choices=list(OPERATORS),
                        help="force: the task's simulated operator with touch and sight "
                             "(default with a task); vision: sight only; script: the seeded "
                             "demo motion (default without a task)")
    record.add_argument("--out", required=True, help="dataset folder")
    add_feedback(record)
    add_hand(record)
    record.add_argument("--rate", type=float, default=20.0, help="recording rate (Hz)")
    record.add_argument("--image-size", type=int, default=128, help="camera images (px)")
    record.add_argument("--seed", type=int, default=0)
    record.add_argument("--max-seconds", type=float,
                        help="cut each episode after this long (simulated s; a task "
                             "operator's default: 40)")
    record.add_argument("--leader", help="record a person on the real leader at this port, "
                                         "with the same episode controls (with --task: each "
                                         "episode graded by the task)")
    record.add_argument("--imu", default="sim", help="with --leader: the wrist IMU's port")
    add_imu_kind(record)
    record.add_argument("--calibration", help="with --leader: the leader calibration file")
    add_slow_usb(record)
    record.add_argument("--trigger-id", type=int,
                        help="with --leader: the gripper trigger's Dynamixel ID (a double "
                             "squeeze starts / saves an episode)")
    add_input(record)
    add_view(record)
    record.set_defaults(run=_record)

    replay = verbs.add_parser("replay", help="restore a recorded episode's states, re-render")
    replay.add_argument("dir")
    replay.add_argument("--episode", type=int, required=True)
    replay.add_argument("--render", help="write an mp4 of the replay here")
    replay.add_argument("--through-controller", action="store_true",
                        help="also re-run the recorded joint targets through the controller")
    replay.set_defaults(run=_replay)

    export = verbs.add_parser("export", help="convert a dataset to another format")
    export.add_argument("format", choices=["lerobot"])
    export.add_argument("dir")
    export.add_argument("--to", required=True)
    export.add_argument("--overwrite", action="store_true")
    export.set_defaults(run=_export)

    dataset = verbs.add_parser("dataset", help="inspect a dataset")
    dataset.add_argument(
        "what", choices=["info", "view"],
        help="info: success rate, failure causes, lengths, dropped frames and the inputs a "
             "policy can use; view: an MP4 of one episode, both cameras over its force plot",
    )
    dataset.add_argument("dir")
    add_json(dataset)
    dataset.add_argument("--episode", type=int, default=0, help="view: which demo_K")
    dataset.add_argument("--out", help="view: the MP4 (default DIR/view_demo_K.mp4)")
    dataset.set_defaults(run=_dataset)


def _record(args: argparse.Namespace) -> int:
    from acef.assembly.demo import loop_line
    from acef.record.session import record_hardware, record_sim

    feedback = args.feedback == "on"
    size = (args.image_size, args.image_size)
    view = {"view": args.view, "view_host": args.view_host, "view_port": args.view_port}
    if args.input != "leader":
        from acef.record.person import record_person

        results = record_person(
            args.robot, args.input, args.out, args.task, task_options(args), feedback=feedback,
            velocity_term=args.velocity_term, rate_hz=args.rate, image_size=size,
            seed=args.seed, **view)
        saved = [r for r in results if r.number is not None]
        print(f"committed {len(saved)} episodes to {args.out} "
              f"({sum(bool(r.success) for r in saved)} successes)")
        return 0
    if args.leader:
        pid = os.getpid()

        def on_event(name: str, value: object) -> None:
            if name == "ready":
                print(f"recording to {args.out}: 'kill -USR1 {pid}' starts/stops an episode, "
                      f"'kill -USR2 {pid}' discards it, Ctrl-C ends the session", flush=True)
            elif name in ("begin", "end", "discard"):
                print(f"episode {value}: {name}", flush=True)

        results = record_hardware(
            args.robot, args.leader, args.out, args.imu, args.imu_kind, args.calibration,
            feedback=feedback, velocity_term=args.velocity_term, rate_hz=args.rate,
            image_size=size, on_event=on_event, accept_slow_usb=args.accept_slow_usb,
            task=args.task, seed=args.seed, trigger_id=args.trigger_id, **view,
        )
        committed = [r for r in results if r.number is not None]
        print(f"committed {len(committed)} episodes to {args.out} "
              f"({sum(bool(r.success) for r in committed)} successful)")
        return 0
    if args.view not in ("auto", "none"):
        from acef.errors import InputError

        raise InputError("--view shows a person's session (--input keyboard|spacemouse or "
                         "--leader PORT); to watch the simulated operator, use "
                         "'acef demo --view web'")
    summary = record_sim(
        args.robot, args.task, args.episodes, args.out, feedback=feedback,
        velocity_term=args.velocity_term, rate_hz=args.rate, image_size=size, seed=args.seed,
        max_seconds=args.max_seconds, operator=args.operator, successes=args.successes,
        hand_input=args.hand,
    )
    rate = summary["success_rate"]
    print(f"{summary['successes']} of {len(summary['outcomes'])} episodes succeeded "
          f"({100 * rate['estimate']:.0f} %, Wilson 95 % [{100 * rate['low']:.0f}, "
          f"{100 * rate['high']:.0f}]; operator {summary['operator']})")
    for cause, count in summary["failures"].items():
        print(f"  failed {count}: {cause}")
    print(
        f"recorded {summary['episodes']} episodes ({summary['frames']} frames) to "
        f"{summary['path']}; control tick median "
        f"{summary['tick_us_median']:.0f} µs, p99 {summary['tick_us_p99']:.0f} µs; "
        f"renderer {summary['render'].get('fps', 0):.1f} frames/s"
    )
    print(loop_line(summary["loop"]))
    return 0


def require_dataset(path: str) -> None:
    from acef.errors import InputError
    from acef.record import dataset_file

    if not dataset_file(path).is_file():
        raise InputError(
            f"no dataset at {path} (expected {dataset_file(path)}); record one with "
            f"'acef record --out {path}'"
        )


def _replay(args: argparse.Namespace) -> int:
    from acef.record.playback import replay

    require_dataset(args.dir)
    print_json(replay(args.dir, args.episode, render_path=args.render,
                      through_controller=args.through_controller))
    return 0


def _export(args: argparse.Namespace) -> int:
    from acef.record import DatasetReader
    from acef.record.lerobot import export_lerobot, validate_lerobot

    require_dataset(args.dir)
    fps = round(DatasetReader(args.dir).env_args["env_kwargs"]["record_hz"])
    export_lerobot(args.dir, args.to, fps, overwrite=args.overwrite)
    problems = validate_lerobot(args.to)
    for problem in problems:
        print(f"acef export: {problem}", file=sys.stderr)
    print(f"wrote LeRobot v3.0 dataset to {args.to}" if not problems else "export has problems")
    return 1 if problems else 0


def _dataset(args: argparse.Namespace) -> int:
    from acef.record import dataset_info, format_info

    require_dataset(args.dir)
    if args.what == "view":
        from acef.record.view import view_episode

        shown = view_episode(args.dir, args.episode, args.out)
        if args.json:
            print_json(shown)
        else:
            print(f"wrote {shown['video']} ({shown['frames']} frames, {shown['width']}x"
                  f"{shown['height']}, {shown['fps']} fps)")
        return 0
    info = dataset_info(args.dir)
    if args.json:
        print_json(info)
    else:
        print(format_info(info))
    return 0
