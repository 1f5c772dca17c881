"""Imitation learning on acef datasets: ACT, training, simulated evaluation, and the parts of
the paper's imitation experiment (`acef.experiments.imitation`). Needs torch (the optional
`learn` extra).

    acef record --task lift --robot panda --episodes 50 --out data/lift   # demonstrations
    train("data/lift", steps=20000, out_ckpt="runs/lift.pt")   # two cameras + qpos (+ force)
    evaluate("runs/lift.pt", episodes=50)                      # task and robot of the dataset
    policy = load_policy("runs/lift.pt"); policy.reset(); action = policy.act(obs)
"""

from __future__ import annotations

try:
    import torch  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError("acef.learn needs torch: pip install 'acef[learn]' "
                      "(on these machines: pip install torch==2.13.0)") from exc

from acef.learn.act import (
    CONFIGS,
    DEFAULT_CONFIG,
    ACTConfig,
    cpu_config,
    make_config,
    paper_config,
    tiny_config,
)
from acef.learn.evaluate import EVAL_SEED, evaluate, evaluate_policy
from acef.learn.inputs import choose_inputs
from acef.learn.train import ACTPolicy, load_policy, train

__all__ = [
    "CONFIGS",
    "DEFAULT_CONFIG",
    "EVAL_SEED",
    "ACTConfig",
    "ACTPolicy",
    "choose_inputs",
    "cpu_config",
    "evaluate",
    "evaluate_policy",
    "load_policy",
    "make_config",
    "paper_config",
    "tiny_config",
    "train",
]
