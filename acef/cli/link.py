"""`acef robot-server`: the robot PC's side of a two-machine session (`acef teleop --follower
tcp://HOST:PORT` is the leader PC's)."""

from __future__ import annotations

import argparse

from acef.cli.options import add_json, add_robot, at_least, positive, print_json, tcp_port


def register(verbs: argparse._SubParsersAction) -> None:
    from acef.assembly.robot_server import BACKENDS
    from acef.link.engage import EngageConfig

    defaults = EngageConfig()
    server = verbs.add_parser(
        "robot-server", help="serve a follower robot to a leader PC over the network")
    add_robot(server)
    server.add_argument("--backend", choices=list(BACKENDS), default="sim",
                        help="; ".join(f"{k}: {doc}" for k, doc in BACKENDS.items())
                        + " (README 'Real robots')")
    server.add_argument("--ip", help="a real robot's controller address (--backend)")
    server.add_argument("--port", type=tcp_port,
                        help="its command port, if not the vendor's (an emulator)")
    server.add_argument("--bind", default="tcp://127.0.0.1:5555",
                        help="where to listen (tcp://0.0.0.0:5555: every interface)")
    server.add_argument("--dead-time-ms", type=positive, default=defaults.dead_time_s * 1e3,
                        help="the robot holds when no fresh command came for this long")
    server.add_argument("--align-bound", type=positive, default=defaults.align_bound_rad,
                        help="rad: after a hold the robot moves again only once the leader's "
                             "joint targets are this close to where it holds")
    server.add_argument("--ramp-s", type=at_least(0.0), default=defaults.ramp_s,
                        help="then it ramps from the held pose to the leader's over this long")
    server.add_argument("--seconds", type=positive, help="stop after this long (default: Ctrl-C)")
    add_json(server)
    server.set_defaults(run=_robot_server)


def _robot_server(args: argparse.Namespace) -> int:
    import signal

    from acef.assembly.robot_server import run_robot_server
    from acef.link.engage import EngageConfig

    def interrupt(signum: int, frame: object) -> None:
        raise KeyboardInterrupt

    for signum in (signal.SIGINT, signal.SIGTERM):  # Ctrl-C, a service manager's stop, and
        signal.signal(signum, interrupt)  # SIGINT where a shell started us in the background
    config = EngageConfig(dead_time_s=args.dead_time_ms / 1e3,
                          align_bound_rad=args.align_bound, ramp_s=args.ramp_s)
    summary = run_robot_server(args.robot, args.backend, args.bind, config, args.seconds,
                               ip=args.ip, port=args.port)
    if args.json:
        print_json(summary)
        return 0
    c, r = summary["commands"], summary["rejected"]
    print(f"{summary['robot']} on {summary['address']}: {summary['steps']} steps, "
          f"{summary['sessions']} sessions, stopped by {summary['stopped_by']}")
    print(f"  commands: {c['received']} received, {c['lost']} lost, {c['reordered']} "
          f"reordered, {c['duplicates']} duplicates, {c['superseded']} superseded")
    print("  rejected: " + ", ".join(f"{k} {v}" for k, v in r.items()))
    print(f"  holds {summary['holds']} (worst {summary['worst_hold_after_ms']:.0f} ms after the "
          f"last command; dead time {summary['dead_time_ms']:.0f} ms), engagements "
          f"{summary['engagements']}, largest target step {summary['worst_target_step_rad']:.4f}"
          " rad")
    if "robot_commands" in summary:
        rc = summary["robot_commands"]
        print("  robot: " + ", ".join(f"{k} {v}" for k, v in rc.items()))
    return 0


def link_line(link: dict) -> str:
    """The link's health in one line (leader side)."""

    def ms(stats: dict, key: str) -> str:
        return "n/a" if stats[key] is None else f"{stats[key]:.2f}"

    rtt, age, s, w = link["rtt"], link["state_age"], link["states"], link["watchdog"]
    return (f"  link {link['address']}: RTT median {ms(rtt, 'median_ms')} ms, p99 "
            f"{ms(rtt, 'p99_ms')} ms; state age median {ms(age, 'median_ms')} ms, p99 "
            f"{ms(age, 'p99_ms')} ms; states lost {s['lost']}, reordered {s['reordered']}, "
            f"duplicates {s['duplicates']}; {w['losses']} losses, {w['recoveries']} "
            f"recoveries, {link['server_restarts']} server restarts")
