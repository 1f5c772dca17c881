"""`acef emulate`: a robot controller emulated on acef's MuJoCo model, for the real client
libraries to talk to (try `acef teleop --backend xarm` or `acef doctor --robot-ip` on it)."""

from __future__ import annotations

import argparse

from acef.cli.options import positive, tcp_port


def register(verbs: argparse._SubParsersAction) -> None:
    emulate = verbs.add_parser("emulate", help="a robot controller emulated in MuJoCo")
    emulate.add_argument("controller", choices=["xarm"])
    emulate.add_argument("--robot", default="xarm7", choices=["xarm6", "xarm7"])
    emulate.add_argument("--host", default="127.0.0.1", help="the address to serve on")
    emulate.add_argument("--port", type=tcp_port, default=50200,
                         help="the command port (a controller's is 502, which needs root)")
    emulate.add_argument("--seconds", type=positive, help="stop after this long (default: Ctrl-C)")
    emulate.set_defaults(run=_emulate)


def _emulate(args: argparse.Namespace) -> int:
    import time

    from acef.emulators.xarm import XArmEmulator

    with XArmEmulator(args.robot, args.host, args.port) as emulator:
        print(f"xArm controller emulator ({args.robot}) on {args.host}: commands on port "
              f"{emulator.control_port}, real-time report on {emulator.report_port}; connect "
              f"with --ip {args.host} --port {emulator.control_port}", flush=True)
        start = time.monotonic()
        try:
            while args.seconds is None or time.monotonic() - start < args.seconds:
                time.sleep(0.2)
        except KeyboardInterrupt:
            pass
        status = emulator.status()
    print(f"stopped: {status['servo_commands']} servo commands, error code "
          f"{status['error_code']}, state {status['state']}")
    return 0
