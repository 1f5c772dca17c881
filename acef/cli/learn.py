"""`acef train` and `acef eval`: policies from datasets (the optional `learn` extra)."""

from __future__ import annotations

import argparse
import re
from types import ModuleType

from acef.cli.options import (
    add_json,
    add_robot,
    file_in,
    file_out,
    folder_out,
    nonneg_int,
    positive,
    positive_int,
    print_json,
)


def torch_device(text: str) -> str:
    """An argparse `type`: a torch device name (whether torch can use it is checked when
    training starts, where torch is imported)."""
    if not re.fullmatch(r"cpu|cuda(:\d+)?|mps|xpu(:\d+)?", text):
        raise argparse.ArgumentTypeError(f"wants a torch device such as cpu, cuda or cuda:1, "
                                         f"got '{text}'")
    return text


def register(verbs: argparse._SubParsersAction) -> None:
    train = verbs.add_parser(
        "train", help="train a policy on a dataset: two cameras + qpos by default, + the force "
                      "channels when it was recorded with feedback on (needs the learn extra)")
    train.add_argument("dir", help="dataset folder (any acef dataset)")
    train.add_argument("--policy", choices=["act"], default="act")
    train.add_argument("--steps", type=positive_int, default=2000, help="total optimiser steps")
    train.add_argument("--out", type=file_out, default="policy.pt", help="checkpoint path")
    train.add_argument("--config",
                       help="model size: cpu (default, fits CPU training), paper (the ACT "
                            "paper's size) or tiny (tests); with --resume: the checkpoint's")
    train.add_argument("--contact", action="store_true",
                       help="the follower's contact-force estimate (force/contact_estimate) as "
                            "an input too (never a default)")
    train.add_argument("--force", action=argparse.BooleanOptionalAction,
                       help="the force channels as inputs (default: on when every episode "
                            "was recorded with feedback on)")
    train.add_argument("--no-cameras", dest="cameras", action="store_false",
                       help="no camera inputs (qpos, and force if chosen, only)")
    train.add_argument("--privileged", action="store_true",
                       help="also the simulator's object poses (analysis only: a real robot "
                            "has no such input)")
    train.add_argument("--resume", action="store_true",
                       help="continue the checkpoint at --out exactly")
    train.add_argument("--log-every", type=positive_int, default=100,
                       help="steps between loss log lines")
    train.add_argument("--threads", type=positive_int,
                       help="torch's intra-op threads (default: torch's own, one per core; "
                            "1 is often faster for the cpu config on a shared machine)")
    train.add_argument("--device", type=torch_device, default="cpu",
                       help="torch device, e.g. cpu or cuda")
    train.set_defaults(run=_train)

    evaluate = verbs.add_parser(
        "eval", help="roll a policy out in simulation on its dataset's task and robot")
    evaluate.add_argument("ckpt", type=file_in, help="a checkpoint written by acef train")
    evaluate.add_argument("--episodes", type=positive_int, default=10)
    evaluate.add_argument("--task", help="refused unless the checkpoint's (default: it)")
    add_robot(evaluate, default=None)
    evaluate.add_argument("--seed", type=nonneg_int, default=100000)
    evaluate.add_argument("--horizon", type=positive,
                          help="seconds per rollout (default: twice the longest demo)")
    evaluate.add_argument("--videos", type=folder_out, default="auto",
                          help="folder for the first rollouts' videos (default CKPT_videos)")
    evaluate.add_argument("--no-videos", dest="videos", action="store_const", const=None)
    add_json(evaluate)
    evaluate.set_defaults(run=_eval)


def learn_package() -> ModuleType:
    """acef.learn, or one clear message when the optional torch extra is missing."""
    try:
        import acef.learn as learn
    except ImportError as exc:
        from acef.errors import InputError

        raise InputError(
            f"policy learning needs torch ({exc}); install it with "
            "'pip install -e \".[learn]\"' (torch==2.13.0, the CPU build)"
        ) from exc
    return learn


def _train(args: argparse.Namespace) -> int:
    from acef.cli.data import require_dataset

    require_dataset(args.dir)
    print_json(learn_package().train(
        args.dir, config=args.config, steps=args.steps, out_ckpt=args.out, resume=args.resume,
        log_every=args.log_every, threads=args.threads, device=args.device, force=args.force,
        contact=args.contact,
        cameras=args.cameras, privileged=args.privileged,
    ))
    return 0


def _eval(args: argparse.Namespace) -> int:
    result = learn_package().evaluate(
        args.ckpt, episodes=args.episodes, task=args.task, robot=args.robot, seed=args.seed,
        horizon_s=args.horizon, videos=args.videos,
    )
    if args.json:
        print_json(result)
        return 0
    ci = result["success"]
    print(f"{result['task']} on {result['robot']}: {result['successes']} of "
          f"{result['episodes']} rollouts succeeded ({100 * ci['estimate']:.0f} %, Wilson 95 % "
          f"[{100 * ci['low']:.0f}, {100 * ci['high']:.0f}]), seeds {result['seeds'][0]}-"
          f"{result['seeds'][1]}, {result['train_steps']} training steps")
    for cause, count in result["failures"].items():
        print(f"  failed {count}: {cause}")
    for video in result["videos"]:
        print(f"  video {video}")
    return 0
