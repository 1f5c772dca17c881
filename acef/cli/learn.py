"""`acef train` and `acef eval`: policies from datasets (the optional `learn` extra)."""

from __future__ import annotations

import argparse
from types import ModuleType

from acef.cli.options import add_robot, print_json


def register(verbs: argparse._SubParsersAction) -> None:
    train = verbs.add_parser("train", help="train a policy on a dataset (needs the learn extra)")
    train.add_argument("dir", help="dataset folder")
    train.add_argument("--policy", choices=["act"], default="act")
    train.add_argument("--steps", type=int, default=2000, help="total optimiser steps")
    train.add_argument("--out", default="policy.pt", help="checkpoint path")
    train.add_argument("--config",
                       help="model size: tiny, tiny_images or paper (default tiny; with "
                            "--resume: the checkpoint's)")
    train.add_argument("--resume", action="store_true")
    train.add_argument("--log-every", type=int, default=100)
    train.add_argument("--threads", type=int)
    train.add_argument("--device", default="cpu")
    train.set_defaults(run=_train)

    evaluate = verbs.add_parser("eval", help="roll a policy out in simulation")
    evaluate.add_argument("ckpt")
    evaluate.add_argument("--task", default="lift")
    evaluate.add_argument("--episodes", type=int, default=10)
    add_robot(evaluate)
    evaluate.add_argument("--seed", type=int, default=100000)
    evaluate.add_argument("--horizon", type=float, help="seconds per rollout")
    evaluate.add_argument("--videos", help="folder for a few rollout videos")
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
        log_every=args.log_every, threads=args.threads, device=args.device,
    ))
    return 0


def _eval(args: argparse.Namespace) -> int:
    print_json(learn_package().evaluate(
        args.ckpt, task=args.task, episodes=args.episodes, robot=args.robot, seed=args.seed,
        horizon_s=args.horizon, videos=args.videos,
    ))
    return 0
