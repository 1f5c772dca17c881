"""`acef bench learn`: how fast the user's path learns Lift from pixels on this machine.

N task-solving demonstrations of Lift on a Panda (`acef record`'s default operator, feedback
on, both cameras), then ACT with the paper's inputs (two cameras + qpos, no force channels),
trained in rounds: after every `eval_every` steps the policy is rolled out on `eval_episodes`
held-out seeds, and the run stops as soon as the success rate reaches `target` (or at
`max_steps`). Rounds resume the checkpoint exactly, so the run is the uninterrupted one.

Reported: training throughput (samples/s over the training time alone), the time to the
target (training + evaluations, and training alone), the recording time, and every round's
success with its Wilson interval. Demonstrations already in `out/data` are reused.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path
from typing import Any

from acef.learn.evaluate import EVAL_SEED, evaluate
from acef.learn.train import train
from acef.record.hdf5 import dataset_file, dataset_info
from acef.record.session import record_sim

TASK, ROBOT = "lift", "panda"


def _demos(out: Path, demos: int, seed: int, progress: bool) -> dict[str, Any]:
    """Record until `demos` episodes succeeded (at most 3× as many attempts), unless done."""
    summary_file = out / "record.json"
    data = out / "data"
    if (dataset_file(data).is_file() and summary_file.is_file()
            and dataset_info(data)["successes"] >= demos):
        return {**json.loads(summary_file.read_text()), "reused": True}
    started = time.perf_counter()
    summary = record_sim(ROBOT, TASK, 3 * demos, data, seed=seed, successes=demos,
                         progress=progress)
    result = {"successes": summary["successes"], "attempts": len(summary["outcomes"]),
              "frames": summary["frames"], "wall_seconds": time.perf_counter() - started}
    summary_file.write_text(json.dumps(result))
    return {**result, "reused": False}


def bench_learn(demos: int = 50, target: float = 0.8, eval_every: int = 2000,
                eval_episodes: int = 10, max_steps: int = 30000,
                out_dir: str | Path = "runs/bench_learn", config: str = "cpu",
                seed: int = 0, threads: int | None = 1, progress: bool = True
                ) -> dict[str, Any]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    recording = _demos(out, demos, seed, progress)
    ckpt = out / "policy.pt"
    rounds: list[dict[str, Any]] = []
    train_s = eval_s = 0.0
    samples = 0
    reached = None
    step = 0
    while step < max_steps:
        step = min(step + eval_every, max_steps)
        fit = train(out / "data", config if not rounds else None, step, ckpt,
                    resume=bool(rounds), force=False, threads=threads, progress=progress)
        train_s += fit["wall_seconds"]
        samples += fit["config"]["batch_size"] * (fit["steps"] - fit["start_step"])
        result = evaluate(ckpt, eval_episodes, seed=EVAL_SEED + seed, videos=None,
                          progress=progress, threads=threads)
        eval_s += result["wall_seconds"]
        rounds.append({"step": step, "loss": fit["final"].get("loss"),
                       "success": result["success"], "failures": result["failures"],
                       "train_seconds": train_s, "eval_seconds": eval_s})
        if progress:
            print(f"bench learn: step {step}, success {result['successes']}/{eval_episodes}, "
                  f"train {train_s:.0f} s, eval {eval_s:.0f} s", file=sys.stderr, flush=True)
        if result["success_rate"] >= target:
            reached = rounds[-1]
            break
    return {
        "task": TASK, "robot": ROBOT, "demos": demos, "inputs": "two cameras + qpos",
        "config": config, "target": target, "eval_episodes": eval_episodes,
        "recording": recording,
        "samples_per_s": samples / train_s if train_s > 0 else None,
        "reached_target": reached is not None,
        "steps_to_target": reached["step"] if reached else None,
        "seconds_to_target": (reached["train_seconds"] + reached["eval_seconds"]
                              if reached else None),
        "train_seconds_to_target": reached["train_seconds"] if reached else None,
        "rounds": rounds, "ckpt": str(ckpt),
    }
