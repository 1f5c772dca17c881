"""`acef record`, `acef dataset`, `acef export`, `acef replay`: demonstrations and their data."""

from __future__ import annotations

import argparse
import logging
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
    dynamixel_id,
    file_out,
    folder_out,
    image_px,
    nonneg_int,
    positive,
    positive_int,
    print_json,
    serial_port,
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
    record.add_argument("--episodes", type=positive_int, default=1,
                        help="episodes to record (with --successes: at most this many)")
    record.add_argument("--successes", type=positive_int,
                        help="stop once this many episodes succeeded")
    record.add_argument("--operator", choices=list(OPERATORS),
                        help="force: the task's simulated operator with touch and sight "
                             "(default with a task); vision: sight only; script: the seeded "
                             "demo motion (default without a task)")
    record.add_argument("--out", type=folder_out, required=True,
                        help="dataset folder: a new one, or with --resume one to add to")
    record.add_argument("--resume", action="store_true",
                        help="add episodes to the dataset at --out, with the seeds after its "
                             "last (refused without: the same seeds again would repeat "
                             "episodes)")
    add_feedback(record)
    add_hand(record)
    record.add_argument("--record-rate", type=positive, default=20.0,
                        help="frames stored per second (Hz; the control loop runs at its own "
                             "rate)")
    record.add_argument("--rate", type=_renamed_rate, help=argparse.SUPPRESS)
    record.add_argument("--image-size", type=image_px, default=128, help="camera images (px)")
    record.add_argument("--seed", type=nonneg_int,
                        help="episode k runs seed SEED + k (default 0; with --resume: one past "
                             "the dataset's last)")
    record.add_argument("--max-seconds", type=positive,
                        help="cut each episode after this long (simulated s; a task "
                             "operator's default: 40)")
    record.add_argument("--leader", type=serial_port,
                        help="record a person on the real leader at this port, with the same "
                             "episode controls (with --task: each episode graded by the task)")
    record.add_argument("--imu", type=serial_port, default="sim",
                        help="with --leader: the wrist IMU's port")
    add_imu_kind(record)
    record.add_argument("--calibration", help="with --leader: the leader calibration file")
    add_slow_usb(record)
    record.add_argument("--trigger-id", type=dynamixel_id,
                        help="with --leader: the gripper trigger's Dynamixel ID (a double "
                             "squeeze starts / saves an episode)")
    add_input(record)
    add_view(record)
    record.add_argument("--verbose", action="store_true",
                        help="every figure of the session, and the loop's missed-deadline "
                             "warnings as they happen (default: one summary line)")
    record.set_defaults(run=_record)

    replay = verbs.add_parser("replay", help="restore a recorded episode's states, re-render")
    replay.add_argument("dir")
    replay.add_argument("--episode", type=nonneg_int, required=True, help="which demo_K")
    replay.add_argument("--render", type=file_out, help="write an mp4 of the replay here")
    replay.add_argument("--through-controller", action="store_true",
                        help="also re-run the recorded joint targets through the controller")
    replay.set_defaults(run=_replay)

    export = verbs.add_parser("export", help="convert a dataset to another format")
    export.add_argument("format", choices=["lerobot"])
    export.add_argument("dir")
    export.add_argument("--to", type=folder_out, required=True, help="the new dataset folder")
    export.add_argument("--overwrite", action="store_true", help="replace what is at --to")
    export.set_defaults(run=_export)

    dataset = verbs.add_parser("dataset", help="inspect a dataset").add_subparsers(
        dest="what", required=True, metavar="WHAT")
    info = dataset.add_parser("info", help="success rate, failure causes, lengths, dropped "
                                           "frames and the inputs a policy can use")
    info.add_argument("dir")
    add_json(info)
    info.set_defaults(run=_dataset_info)
    view = dataset.add_parser("view", help="an MP4 of one episode, both cameras over its "
                                           "force plot")
    view.add_argument("dir")
    view.add_argument("--episode", type=nonneg_int, default=0, help="which demo_K")
    view.add_argument("--out", type=file_out, help="the MP4 (default DIR/view_demo_K.mp4)")
    add_json(view)
    view.set_defaults(run=_dataset_view)


def _renamed_rate(text: str) -> float:
    raise argparse.ArgumentTypeError(
        f"record's --rate is now --record-rate {text} (frames stored per second; --rate is "
        "the control loop's rate in 'acef teleop')")


def _first_seed(args: argparse.Namespace) -> int:
    """The seed of this session's first episode: a dataset that already holds episodes is
    added to only with --resume, after its last seed (the same seeds again would record
    the same episodes twice)."""
    from acef.errors import InputError
    from acef.record import DatasetReader, dataset_file

    held: list[int] = []
    if dataset_file(args.out).is_file():
        with DatasetReader(args.out) as reader:
            held = [int(reader.episode_attrs(k).get("seed", k)) for k in reader]
    if not held:
        if args.resume:
            raise InputError(f"--resume: no episodes at {args.out} to add to; leave out "
                             "--resume to record a new dataset")
        return args.seed or 0
    seeds = f"seeds {min(held)}-{max(held)}"
    if not args.resume:
        raise InputError(f"{args.out} already holds {len(held)} episodes ({seeds}); add "
                         f"--resume to record more with seeds from {max(held) + 1}, or give "
                         "a new --out")
    if args.seed is not None and args.seed <= max(held):
        raise InputError(f"--seed {args.seed}: {args.out} already holds {seeds}; leave out "
                         f"--seed to continue at {max(held) + 1}")
    return max(held) + 1 if args.seed is None else args.seed


def _saved_episodes(out: str) -> int:
    from acef.record import DatasetReader, dataset_file

    if not dataset_file(out).is_file():
        return 0
    with DatasetReader(out) as reader:
        return len(reader)


def _record(args: argparse.Namespace) -> int:
    """Record; Ctrl-C keeps every episode committed so far and says how many there are."""
    if args.input == "leader" and args.task_option:
        from acef.errors import InputError

        raise InputError("--task-option sets up a person's task scene (--input keyboard|"
                         "spacemouse); the simulated operator and the leader record the "
                         "task's own settings: leave it out")
    args.seed = _first_seed(args)
    if not args.verbose:  # counted in the summary instead
        logging.getLogger("acef.teleop").setLevel(logging.ERROR)
    before = _saved_episodes(args.out)
    try:
        return _record_session(args)
    except KeyboardInterrupt:
        saved = _saved_episodes(args.out) - before
        after_bar = "\n" if sys.stderr.isatty() else ""  # the progress bar's line is open
        print(f"{after_bar}acef record: stopped by Ctrl-C; {saved} episodes saved in "
              f"{args.out}", file=sys.stderr)
        return 130


def _record_session(args: argparse.Namespace) -> int:
    from acef.assembly.demo import loop_line
    from acef.record.session import record_hardware, record_line, record_sim

    feedback = args.feedback == "on"
    size = (args.image_size, args.image_size)
    view = {"view": args.view, "view_host": args.view_host, "view_port": args.view_port}
    if args.input != "leader":
        from acef.record.person import record_person

        results = record_person(
            args.robot, args.input, args.out, args.task, task_options(args), feedback=feedback,
            velocity_term=args.velocity_term, rate_hz=args.record_rate, image_size=size,
            seed=args.seed, cue=args.cue, **view)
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
            feedback=feedback, velocity_term=args.velocity_term, rate_hz=args.record_rate,
            image_size=size, on_event=on_event, accept_slow_usb=args.accept_slow_usb,
            task=args.task, seed=args.seed, trigger_id=args.trigger_id, cue=args.cue, **view,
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
    from acef.teleop.stalls import StallFloor, floor_line

    floor = StallFloor(busy_helpers=True)
    print(f"measuring the machine's stall floor ({floor.window_s:.0f} s)…", file=sys.stderr)
    floor.measure()  # with the other CPUs busy, as the renderer keeps them
    summary = record_sim(
        args.robot, args.task, args.episodes, args.out, feedback=feedback,
        velocity_term=args.velocity_term, rate_hz=args.record_rate, image_size=size,
        seed=args.seed, max_seconds=args.max_seconds, operator=args.operator,
        successes=args.successes, hand_input=args.hand, cue=args.cue,
    )
    print(f"measuring the machine's stall floor ({floor.window_s:.0f} s)…", file=sys.stderr)
    figure = floor.measure().figure(summary["loop"], summary["tick_us_median"])
    if args.verbose:
        rate = summary["success_rate"]
        print(f"{summary['successes']} of {len(summary['outcomes'])} episodes succeeded "
              f"({100 * rate['estimate']:.0f} %, Wilson 95 % [{100 * rate['low']:.0f}, "
              f"{100 * rate['high']:.0f}]; operator {summary['operator']})")
        for cause, n in summary["failures"].items():
            print(f"  failed {n}: {cause}")
        print(
            f"recorded {summary['episodes']} episodes ({summary['frames']} frames) to "
            f"{summary['path']}; control tick median "
            f"{summary['tick_us_median']:.0f} µs, p99 {summary['tick_us_p99']:.0f} µs; "
            f"renderer {summary['render'].get('fps', 0):.1f} frames/s"
        )
        print(loop_line(summary["loop"]))
        print(floor_line(figure))
    print(record_line(summary, figure))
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
    from acef.errors import InputError
    from acef.record import DatasetReader
    from acef.record.lerobot import export_lerobot, validate_lerobot

    require_dataset(args.dir)
    if os.path.exists(args.to) and not args.overwrite:
        raise InputError(f"{args.to} already exists; add --overwrite to replace it, or give a "
                         "new --to")
    fps = round(DatasetReader(args.dir).env_args["env_kwargs"]["record_hz"])
    export_lerobot(args.dir, args.to, fps, overwrite=args.overwrite)
    problems = validate_lerobot(args.to)
    for problem in problems:
        print(f"acef export: {problem}", file=sys.stderr)
    print(f"wrote LeRobot v3.0 dataset to {args.to}" if not problems else "export has problems")
    return 1 if problems else 0


def _dataset_view(args: argparse.Namespace) -> int:
    from acef.record.view import view_episode

    require_dataset(args.dir)
    shown = view_episode(args.dir, args.episode, args.out)
    if args.json:
        print_json(shown)
    else:
        print(f"wrote {shown['video']} ({shown['frames']} frames, {shown['width']}x"
              f"{shown['height']}, {shown['fps']} fps)")
    return 0


def _dataset_info(args: argparse.Namespace) -> int:
    from acef.record import dataset_info, format_info

    require_dataset(args.dir)
    info = dataset_info(args.dir)
    if args.json:
        print_json(info)
    else:
        print(format_info(info))
    return 0
