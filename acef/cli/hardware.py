"""`acef calibrate` and `acef doctor`: set up and check the hardware."""

from __future__ import annotations

import argparse

from acef.cli.options import add_imu_kind, add_json

DEFAULT_BAUD = 4_000_000


def register(verbs: argparse._SubParsersAction) -> None:
    calibrate = verbs.add_parser("calibrate", help="guided calibration of the leader or a glove")
    calibrate.add_argument("what", choices=["leader", "glove"])
    calibrate.add_argument("--port", required=True,
                           help="serial port of the leader; glove: its UDP port on 127.0.0.1")
    calibrate.add_argument("--baud", type=int, default=DEFAULT_BAUD)
    calibrate.add_argument("--out", help="calibration file (default: ~/.config/acef/…)")
    calibrate.set_defaults(run=_calibrate)

    doctor = verbs.add_parser("doctor", help="what is connected, rates, latency, rendering")
    doctor.add_argument("--leader", help="serial port of the leader")
    doctor.add_argument("--imu", help="serial port of the IMU")
    add_imu_kind(doctor)
    add_json(doctor)
    doctor.set_defaults(run=_doctor)


def _calibrate(args: argparse.Namespace) -> int:
    if args.what == "glove":
        return _calibrate_glove(args)
    from acef.devices.calibration import calibrate_leader
    from acef.devices.dynamixel import DynamixelBus

    # a one-off guided routine, not a real-time loop: a slow USB adapter only slows it down
    with DynamixelBus(args.port, (1, 2, 3), baud=args.baud, latency_policy="warn") as bus:
        calibration = calibrate_leader(bus, prompt=input, out=args.out)
    print(f"saved the calibration of motors {list(calibration.ids)}")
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

    checks = run_doctor(args.leader, args.imu, args.imu_kind)
    print(report_json(checks) if args.json else format_report(checks))
    return exit_code(checks)
