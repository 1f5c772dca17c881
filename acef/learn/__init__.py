"""Imitation learning on acef datasets: ACT, training, simulated evaluation, and the parts of
the paper's imitation experiment (`acef.experiments.imitation`). Needs torch (the optional
`learn` extra).

    teleop_demos("lift", 20, "data/lift")        # simulated operator through the leader
    scripted_lift_demos(20, "data/lift")                   # or record with `acef record`
    train("data/lift", "tiny", steps=1000, out_ckpt="runs/lift.pt")
    evaluate("runs/lift.pt", task="lift", episodes=20)
    policy = load_policy("runs/lift.pt"); policy.reset(); action = policy.act(obs)
"""

from __future__ import annotations

try:
    import torch  # noqa: F401
except ImportError as exc:  # pragma: no cover - depends on the install
    raise ImportError("acef.learn needs torch: pip install 'acef[learn]' "
                      "(on these machines: pip install torch==2.13.0)") from exc

from acef.learn.act import ACTConfig, make_config, paper_config, tiny_config, tiny_image_config
from acef.learn.evaluate import EVAL_SEED, evaluate, evaluate_policy
from acef.learn.scripted import scripted_lift_demos
from acef.learn.teleop import MAX_SECONDS, TASKS, teleop_demos
from acef.learn.train import ACTPolicy, load_policy, train

__all__ = [
    "EVAL_SEED",
    "MAX_SECONDS",
    "TASKS",
    "ACTConfig",
    "ACTPolicy",
    "evaluate",
    "evaluate_policy",
    "load_policy",
    "make_config",
    "paper_config",
    "scripted_lift_demos",
    "teleop_demos",
    "tiny_config",
    "tiny_image_config",
    "train",
]
