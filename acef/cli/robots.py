"""`acef robots`: the registered follower robots."""

from __future__ import annotations

import argparse

from acef.cli.options import add_json, print_json


def register(verbs: argparse._SubParsersAction) -> None:
    robots = verbs.add_parser("robots", help="list the registered follower robots")
    add_json(robots)
    robots.set_defaults(run=_robots)


def _robots(args: argparse.Namespace) -> int:
    from acef.ik.solver import AugmentedIK
    from acef.robots.model import resolve_model_path
    from acef.robots.registry import builtin_robots, get_spec

    rows = []
    for name in builtin_robots():
        spec = get_spec(name)
        rows.append({
            "name": spec.name,
            "dof": spec.dof,
            "model_source": spec.model,
            "model_path": str(resolve_model_path(spec.model, spec.source.parent)),
            "ee_frame": spec.ee_frame,
            "gripper": spec.end_effector.model if spec.end_effector else None,
            "elbow_joint": spec.elbow_joint,
            "base_yaw_offset": AugmentedIK(spec).yaw_offset if args.json else None,
            "description": spec.description,
            "spec_file": str(spec.source),
        })
    if args.json:
        print_json(rows)
        return 0
    print(f"{'name':<9}{'dof':>4}  {'model':<38}{'ee frame':<12}description")
    for r in rows:
        print(f"{r['name']:<9}{r['dof']:>4}  {r['model_source']:<38}{r['ee_frame']:<12}"
              f"{r['description']}")
    return 0
