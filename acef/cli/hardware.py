"""`acef calibrate` and `acef doctor`: set up and check the hardware."""

from __future__ import annotations

import argparse

from acef.cli.options import add_imu_kind, add_json, file_out, positive_int, tcp_port

DEFAULT_BAUD = 4_000_000


def register(verbs: argparse._SubParsersAction) -> None:
    calibrate = verbs.add_parser("calibrate", help="guided calibration of the leader or a glove")
    calibrate.add_argument("what", choices=["leader", "glove"])
    calibrate.add_argument("--port", required=True,
                           help="serial port of the leader; glove: its UDP port on 127.0.0.1")
    calibrate.add_argument("--baud", type=positive_int, default=DEFAULT_BAUD,
                           help="the leader's bus baud rate")
    calibrate.add_argument("--out", type=file_out,
                           help="calibration file (default: ~/.config/acef/…)")
    calibrate.add_argument("--leader-type", choices=["acef", "joint-copy"], default="acef",
                           help="joint-copy: a replica of --robot, one motor per joint (IDs "
                                "1..n), calibrated in the robot's home pose")
    calibrate.add_argument("--robot", default="panda",
                           help="joint-copy: the robot the leader replicates")
    calibrate.set_defaults(run=_calibrate)

    doctor = verbs.add_parser("doctor", help="what is connected, rates, latency, rendering")
    doctor.add_argument("--leader", help="serial port of the leader")
    doctor.add_argument("--imu", help="serial port of the IMU")
    add_imu_kind(doctor)
    doctor.add_argument("--robot-ip", help="a robot controller's address: reachable, firmware, "
                        "mode, state, errors (xArm); RTDE, robot and safety mode (UR)")
    doctor.add_argument("--robot-port", type=tcp_port,
                        help="an xArm's command port, if not 502 (an emulator)")
    doctor.add_argument("--robot-kind", choices=["xarm", "ur"], default="xarm",
                        help="the controller at --robot-ip")
    add_json(doctor)
    doctor.set_defaults(run=_doctor)


def _calibrate(args: argparse.Namespace) -> int:
    if args.what == "glove":
        return _calibrate_glove(args)
    from acef.devices.calibration import calibrate_leader
    from acef.devices.dynamixel import DynamixelBus

    if args.leader_type == "joint-copy":
        return _calibrate_replica(args)
    # a one-off guided routine, not a real-time loop: a slow USB adapter only slows it down
    with DynamixelBus(args.port, (1, 2, 3), baud=args.baud, latency_policy="warn") as bus:
        calibration = calibrate_leader(bus, prompt=input, out=args.out)
    print(f"saved the calibration of motors {list(calibration.ids)}")
    return 0


def _calibrate_replica(args: argparse.Namespace) -> int:
    from acef.devices.calibration import calibrate_leader
    from acef.devices.dynamixel import DynamixelBus
    from acef.devices.replica_hw import replica_calibration_path
    from acef.leader.replica import ReplicaChain
    from acef.robots.registry import get_spec

    spec = get_spec(args.robot)
    motions = [f"the way joint {j + 1} of the {spec.name} turns positive"
               for j in range(spec.dof)]
    with DynamixelBus(args.port, tuple(range(1, spec.dof + 1)), baud=args.baud,
                      latency_policy="warn") as bus:
        calibration = calibrate_leader(
            bus, prompt=input, out=args.out or replica_calibration_path(spec.name),
            spec=ReplicaChain.of(spec), pose=spec.home, motions=motions,
            pose_description=f"the {spec.name}'s home pose, {spec.home.round(2).tolist()} rad")
    print(f"saved the calibration of the {spec.name} replica, motors {list(calibration.ids)}")
    return 0


def _calibrate_glove(args: argparse.Namespace) -> int:
    from acef.devices.hand.glove import UdpJsonGlove
    from acef.devices.hand.glove_calibration import calibrate_glove, default_hand_calibration_path
    from acef.errors import InputError

    if not args.port.isdigit():
        raise InputError(f"a glove's --port is a UDP port number, got '{args.port}'")
    with UdpJsonGlove(int(args.port)) as glove:
        calibration = calibrate_glove(glove, prompt=input, out=args.out)
    print(f"saved the glove calibration ({calibration.joint_counts} joints per finger) to "
          f"{args.out or default_hand_calibration_path()}")
    return 0


def _doctor(args: argparse.Namespace) -> int:
    from acef.devices.doctor import exit_code, format_report, report_json, run_doctor

    checks = run_doctor(args.leader, args.imu, args.imu_kind, robot_ip=args.robot_ip,
                        robot_port=args.robot_port, robot_kind=args.robot_kind)
    print(report_json(checks) if args.json else format_report(checks))
    return exit_code(checks)
