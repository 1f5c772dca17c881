"""`acef teleop`: the closed loop on whatever is on the ports — real drivers, or simulation."""

from __future__ import annotations

import argparse

from acef.cli.options import (
    add_feedback,
    add_imu_kind,
    add_input,
    add_json,
    add_robot,
    add_slow_usb,
    add_view,
    dynamixel_id,
    feedback_config,
    positive,
    print_json,
    serial_port,
    tcp_port,
    udp_port,
)

LEADER_TYPES = {"acef": "acef", "joint-copy": "joint_copy"}  # CLI name → library device


def register(verbs: argparse._SubParsersAction) -> None:
    from acef.assembly.session import HARDWARE_RATE_HZ
    from acef.followers import BACKENDS

    teleop = verbs.add_parser("teleop", help="the closed loop on real or simulated parts")
    add_robot(teleop)
    teleop.add_argument("--backend", choices=["sim", *BACKENDS], default="sim",
                        help="the follower: sim (simulated) or a real robot in this process "
                             "(README 'Real robots')")
    teleop.add_argument("--ip", help="the real robot's controller address (--backend)")
    teleop.add_argument("--port", type=tcp_port,
                        help="the controller's command port, if not the vendor's (an emulator)")
    teleop.add_argument("--leader", type=serial_port, default="sim",
                        help="serial port of the leader, or sim")
    teleop.add_argument("--leader-type", choices=list(LEADER_TYPES), default="acef",
                        help="acef: the 3-DoF leader with IK and the force cue; joint-copy: a "
                             "GELLO-style replica of the robot, one Dynamixel per joint, read "
                             "only (no IMU, no cue)")
    teleop.add_argument("--imu", type=serial_port, default="sim",
                        help="serial port of the wrist IMU, or sim")
    teleop.add_argument("--follower", default="sim",
                        help="the robot: sim (simulated, in this process) or tcp://HOST:PORT "
                             "of an `acef robot-server` on the robot PC")
    add_imu_kind(teleop)
    teleop.add_argument("--calibration", help="leader calibration file (default: ~/.config)")
    teleop.add_argument("--trigger-id", type=dynamixel_id,
                        help="Dynamixel ID of the gripper trigger on the leader's bus")
    teleop.add_argument("--trigger-calibration",
                        help="trigger calibration file (default: next to the leader's, "
                             "<leader stem>.trigger.json)")
    teleop.add_argument("--glove", type=udp_port, metavar="UDP_PORT",
                        help="a glove bridge streaming to this port on 127.0.0.1 drives the "
                             "robot's dexterous hand (e.g. 14043)")
    teleop.add_argument("--hand-calibration",
                        help="glove calibration file (default: ~/.config/acef/…)")
    teleop.add_argument("--seconds", type=positive,
                        help="stop after this long (default: Ctrl-C)")
    teleop.add_argument("--rate", type=positive,
                        help=f"the control loop's rate with a real leader or --input (Hz, "
                             f"default {HARDWARE_RATE_HZ:g}; must divide the 1 kHz physics "
                             "rate); the simulated leader runs at the physics rate")
    add_feedback(teleop, default=None)  # on with ACE-F; a joint-copy leader has no cue
    add_slow_usb(teleop)
    add_input(teleop)
    add_view(teleop)
    add_json(teleop)
    teleop.set_defaults(run=_teleop)


def _teleop(args: argparse.Namespace) -> int:
    import sys

    from acef.assembly.demo import loop_line
    from acef.assembly.person import run_input_teleop
    from acef.assembly.session import HARDWARE_RATE_HZ, run_teleop
    from acef.cli.link import link_line
    from acef.cli.options import task_options
    from acef.errors import DeviceError, InputError, SafetyStop
    from acef.robots.registry import get_spec

    if args.leader == "sim" and args.input == "leader" and args.rate is not None:
        raise InputError("--rate sets the loop rate with a real leader (--leader PORT) or "
                         "--input keyboard|spacemouse; the simulated leader runs at the 1 kHz "
                         "physics rate: leave out --rate")
    rate = HARDWARE_RATE_HZ if args.rate is None else args.rate
    if args.leader == "sim" and args.trigger_id is not None:
        raise InputError("--trigger-id needs a real leader (--leader PORT)")
    leader_type = LEADER_TYPES[args.leader_type]
    if args.feedback is None:
        args.feedback = "on" if leader_type == "acef" else "off"
    if args.leader == "sim" and args.glove is not None:
        raise InputError("--glove needs a real leader (--leader PORT); for the simulated glove "
                         "profile run `acef demo --robot panda-inspire --hand glove`")
    if args.input == "leader" and (args.task or args.task_option):
        raise InputError("--task needs --input keyboard|spacemouse (the leader's session runs "
                         "the free-space scene)")
    if args.input != "leader" and args.follower != "sim":
        raise InputError("--follower tcp://... needs the leader (--input leader): the keyboard "
                         "and the SpaceMouse drive the simulated robot in this process")
    if args.input != "leader" and args.backend != "sim":
        raise InputError(f"--backend {args.backend} needs the leader (--input leader): the "
                         "keyboard and the SpaceMouse drive the simulated robot in this process")
    if args.input != "leader" and leader_type != "acef":
        raise InputError("--leader-type joint-copy is a leader; leave out --input")
    view = {"view": args.view, "view_host": args.view_host, "view_port": args.view_port}
    try:
        if args.input != "leader":
            result = run_input_teleop(
                get_spec(args.robot), args.input, args.seconds, rate,
                feedback_config(args), args.task, task_options(args), **view)
        else:
            result = run_teleop(
                args.robot, args.leader, args.imu, args.imu_kind, args.seconds, rate,
                args.calibration, feedback_config(args), trigger_id=args.trigger_id,
                trigger_calibration=args.trigger_calibration,
                accept_slow_usb=args.accept_slow_usb, glove_port=args.glove,
                hand_calibration=args.hand_calibration, follower=args.follower,
                backend=args.backend, robot_ip=args.ip, robot_port=args.port,
                leader_type=leader_type, **view,
            )
    except (DeviceError, SafetyStop) as exc:
        print(f"acef teleop: {exc}\nleader torque is off; the follower holds.", file=sys.stderr)
        return 2
    if args.json:
        print_json(vars(result))
        return 0
    print(f"{result.ticks} ticks in {result.seconds:.1f} s: {result.rate_hz:.0f} Hz, "
          f"stopped by {result.stopped_by}")
    print(loop_line(result.loop))
    if result.cue:
        print(f"  {result.cue}")
    if "link" in result.loop:
        print(link_line(result.loop["link"]))
    for name, value in result.loop["stages"].items():
        print(f"  {name:<9} median {value['median_us']:7.1f} µs  p99 {value['p99_us']:7.1f} µs")
    return 0
