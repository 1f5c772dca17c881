"""Training ACT on an acef dataset, checkpoints, and the deployable policy object.

A checkpoint is one `torch.save` file holding everything needed to continue or to deploy:
config, normalisation stats, key layout, the dataset's env_args (the policy rate), model and
optimizer state, the step count and the RNG states. It loads with `weights_only=True` (plain
tensors, numbers, strings and lists only), so opening a checkpoint cannot run code.

Determinism: the same config seed, dataset and step count give the same weights, and a run
resumed from a checkpoint continues exactly as the uninterrupted run would have (the batch
sampler's and dropout's RNG states are checkpointed). The caller's global torch RNG is left
as it was.
"""

from __future__ import annotations

import contextlib
import json
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from acef.errors import InputError
from acef.feedback.spring import FeedbackConfig
from acef.learn.act import (
    ACT,
    DEFAULT_CONFIG,
    ACTConfig,
    TemporalEnsembler,
    act_loss,
    make_config,
)
from acef.learn.data import DemoDataset, Stats, resize_images
from acef.learn.inputs import check_keys, choose_inputs
from acef.record.hdf5 import DatasetReader

FORMAT = "acef-act-1"


def log_path(ckpt: str | Path) -> Path:
    """The JSON-lines loss log that sits next to checkpoint `ckpt`."""
    return Path(ckpt).with_suffix(".jsonl")


def loss_plot_path(ckpt: str | Path) -> Path:
    """The loss curve PNG that sits next to checkpoint `ckpt`."""
    path = Path(ckpt)
    return path.with_name(f"{path.stem}_loss.png")


def plot_losses(log: Path, png: Path) -> None:
    """The loss log's total, L1 and KL against the step, log-scaled, as a PNG."""
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib import pyplot as plt

    rows = [json.loads(line) for line in log.read_text().splitlines() if line.strip()]
    if not rows:
        return
    fig, ax = plt.subplots(figsize=(6, 3.5), dpi=100)
    steps = [r["step"] for r in rows]
    for key in ("loss", "l1", "kl"):
        ax.plot(steps, [max(r[key], 1e-8) for r in rows], label=key)
    ax.set_yscale("log")
    ax.set_xlabel("step")
    ax.set_title(f"ACT training: {png.stem.removesuffix('_loss')}")
    ax.legend()
    fig.tight_layout()
    fig.savefig(png)
    plt.close(fig)


def _slices_to_list(slices: dict[str, slice]) -> list[list[Any]]:
    return [[k, s.start, s.stop] for k, s in slices.items()]


def _slices_from_list(rows: list[list[Any]]) -> dict[str, slice]:
    return {k: slice(int(a), int(b)) for k, a, b in rows}


def _optimizer(model: ACT, cfg: ACTConfig) -> torch.optim.AdamW:
    backbone = [p for n, p in model.named_parameters() if n.startswith("backbone.")]
    rest = [p for n, p in model.named_parameters() if not n.startswith("backbone.")]
    groups = [{"params": rest, "lr": cfg.lr}]
    if backbone:
        groups.append({"params": backbone, "lr": cfg.backbone_lr})
    return torch.optim.AdamW(groups, weight_decay=cfg.weight_decay)


def _to_cpu(tree: Any) -> Any:
    """A state dict with every tensor moved to the CPU (checkpoints load anywhere)."""
    if isinstance(tree, torch.Tensor):
        return tree.detach().cpu()
    if isinstance(tree, dict):
        return {k: _to_cpu(v) for k, v in tree.items()}
    if isinstance(tree, list | tuple):
        return type(tree)(_to_cpu(v) for v in tree)
    return tree


def save_checkpoint(path: Path, payload: dict[str, Any]) -> None:
    """Atomically: a crash mid-save leaves the previous checkpoint intact."""
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp")
    torch.save(payload, tmp)
    os.replace(tmp, path)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """A checkpoint `acef train` wrote; any other file (a dataset, a truncated copy, another
    program's weights) is one clear error, not torch's unpickling traceback."""
    try:
        payload = torch.load(Path(path), map_location="cpu", weights_only=True)
    except (FileNotFoundError, IsADirectoryError, PermissionError):
        raise
    except Exception:  # torch raises UnpicklingError, RuntimeError, EOFError, ... (its
        # message suggests weights_only=False, which would run code from the file)
        raise InputError(f"{path} is not an acef checkpoint (torch cannot load it); give one "
                         "written by 'acef train DIR --out CKPT'") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        found = payload.get("format") if isinstance(payload, dict) else type(payload).__name__
        raise InputError(f"{path}: not an acef ACT checkpoint (format {found!r}); give one "
                         "written by 'acef train DIR --out CKPT'")
    return payload


def check_device(device: str) -> torch.device:
    """The torch device to train on, refused at once (before the dataset is read) when this
    torch cannot use it."""
    try:
        where = torch.device(device)
    except (RuntimeError, ValueError) as exc:
        raise InputError(f"device '{device}': {exc}; use e.g. cpu or cuda") from None
    if where.type == "cuda" and not torch.cuda.is_available():
        build = f"CUDA {torch.version.cuda}" if torch.version.cuda else "no CUDA"
        raise InputError(f"device '{device}': torch {torch.__version__} ({build}) sees no "
                         "CUDA GPU here; train with --device cpu")
    if where.type == "cuda" and where.index is not None \
            and where.index >= torch.cuda.device_count():
        raise InputError(f"device '{device}': this machine has {torch.cuda.device_count()} "
                         "CUDA GPU(s), numbered from 0")
    if where.type == "mps" and not torch.backends.mps.is_available():
        raise InputError(f"device '{device}': no Apple GPU (MPS) here; train with --device "
                         "cpu")
    if where.type not in ("cpu", "cuda", "mps"):
        raise InputError(f"device '{device}': acef trains on cpu, cuda or mps")
    return where


def _progress(step: int, total: int, loss: float, started: float) -> None:
    tty = sys.stderr.isatty()
    width = 24
    filled = round(width * step / total) if total else width
    line = (f"train act [{'#' * filled}{'.' * (width - filled)}] step {step}/{total} "
            f"loss {loss:.4f} {time.perf_counter() - started:.1f} s")
    end = "\n" if step == total or not tty else ""
    print(("\r" if tty else "") + line, end=end, file=sys.stderr, flush=True)


def dataset_meta(path: str | Path) -> dict[str, Any]:
    """What training needs to know of a dataset before reading it: its schema, env_args and
    the attributes of its successful episodes (those it trains on)."""
    with DatasetReader(path) as reader:
        if reader.features is None or len(reader) == 0:
            raise InputError(f"{path}: not an acef dataset with episodes")
        attrs = [reader.episode_attrs(k) for k in reader]
        env_args = reader.env_args
        features = reader.features
    used = [a for a in attrs if a.get("success", True)]
    kwargs = env_args.get("env_kwargs", {})
    return {
        "features": features, "env_args": env_args,
        "task": env_args.get("env_name"), "robot": kwargs.get("robot"),
        "feedback_on": bool(used) and all(bool(a.get("feedback")) for a in used),
        "velocity_term": str(next((a["velocity_term"] for a in used if "velocity_term" in a),
                                  FeedbackConfig().velocity_term)),
    }


def train(
    dataset_dir: str | Path,
    config: ACTConfig | str | None = None,
    steps: int = 2000,
    out_ckpt: str | Path = "policy.pt",
    resume: bool = False,
    log_every: int = 100,
    save_every: int | None = None,
    progress: bool = True,
    threads: int | None = None,
    device: str = "cpu",
    force: bool | None = None,
    cameras: bool = True,
    privileged: bool = False,
    contact: bool = False,
) -> dict[str, Any]:
    """Train until the step count reaches `steps` (in total: a resumed run does the rest).

    `config` is a preset name ("cpu", the default; "tiny"; "paper"), whose inputs are chosen
    from the dataset by `acef.learn.inputs` (`cameras`, `force` — None: on when the dataset
    was recorded with feedback on —, `contact`: the follower's contact estimate, `privileged`),
    or an `ACTConfig` used as it is. With `resume` the checkpoint's config and stats are used
    (a different `config` is an error) and the loss log is appended to. A checkpoint is
    written every `save_every` steps (default: only at the end), the loss curve as a PNG
    beside it. `threads` sets torch's intra-op threads for the run. Returns a summary
    (losses, timing, paths). `device` ("cuda" for the paper config) is where the model
    trains; checkpoints always hold CPU tensors (bitwise resume is promised on the CPU: CUDA
    dropout draws from its own generator, which is not checkpointed).
    """
    if steps < 1:
        raise InputError(f"steps must be at least 1, got {steps}")
    where = check_device(device)
    out = Path(out_ckpt)
    meta = dataset_meta(dataset_dir)
    wanted: ACTConfig | None = None
    if isinstance(config, ACTConfig):
        wanted = config
        check_keys(meta["features"], (*config.state_keys, *config.camera_keys),
                   str(dataset_dir))
    elif config is not None or not resume:
        chosen = choose_inputs(meta["features"], meta["feedback_on"], cameras=cameras,
                               force=force, contact=contact, privileged=privileged,
                               where=str(dataset_dir))
        wanted = make_config(config or DEFAULT_CONFIG, state_keys=chosen.state_keys,
                             camera_keys=chosen.camera_keys)
    payload = load_checkpoint(out) if resume else None
    if payload is not None:
        cfg = ACTConfig.from_dict(payload["config"])
        if wanted is not None and wanted != cfg:
            raise InputError(f"{out}: resuming with a config different from the checkpoint's "
                             "(resume without --config and input options)")
    else:
        assert wanted is not None
        cfg = wanted
    stats = Stats.from_dict(payload["stats"]) if payload is not None else None
    ds = DemoDataset(dataset_dir, cfg.state_keys, cfg.action_keys, cfg.chunk, cfg.camera_keys,
                     stats, image_size=cfg.image_size)
    start = int(payload["step"]) if payload is not None else 0
    if start > steps:
        raise InputError(f"{out} is already at step {start}: resume to a total above it "
                         f"(--steps {start + steps}), or train a new one (another --out)")
    log = log_path(out)
    if payload is None:
        log.parent.mkdir(parents=True, exist_ok=True)
        log.write_text("")
    with torch_threads(threads):
        return _train(ds, cfg, payload, out, log, start, steps, log_every, save_every,
                      progress, dataset_dir, where, meta)


@contextlib.contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """torch's intra-op thread count set to `n` (None: unchanged) for a block, then restored.

    Small models are dominated by per-op overhead: on a shared CPU one thread beats two by a
    wide margin (measured 75 vs 590 ms per tiny training step with other jobs running).
    """
    saved = torch.get_num_threads()
    if n is not None:
        torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(saved)


def _train(ds: DemoDataset, cfg: ACTConfig, payload: dict[str, Any] | None, out: Path,
           log: Path, start: int, steps: int, log_every: int, save_every: int | None,
           progress: bool, dataset_dir: str | Path, device: torch.device,
           meta: dict[str, Any]) -> dict[str, Any]:
    started = time.perf_counter()
    window: list[dict[str, float]] = []
    first_loss: float | None = None
    last: dict[str, float] = {}
    with torch.random.fork_rng(devices=[]):
        torch.manual_seed(cfg.seed)
        model = ACT(cfg, ds.state_dim, ds.action_dim, ds.image_size)
        if payload is not None:
            model.load_state_dict(payload["model"])
        model.to(device)
        optimizer = _optimizer(model, cfg)
        sampler = torch.Generator().manual_seed(cfg.seed + 1)
        if payload is not None:
            optimizer.load_state_dict(payload["optimizer"])
            torch.set_rng_state(payload["rng"]["torch"])
            sampler.set_state(payload["rng"]["sampler"])

        def checkpoint(step: int) -> None:
            save_checkpoint(out, {
                "format": FORMAT, "config": cfg.to_dict(), "stats": ds.stats.to_dict(),
                "state_dim": ds.state_dim, "action_dim": ds.action_dim,
                "image_size": list(ds.image_size) if ds.image_size else None,
                "state_slices": _slices_to_list(ds.state_slices),
                "action_slices": _slices_to_list(ds.action_slices),
                "env_args": json.dumps(ds.env_args), "dataset": str(dataset_dir),
                "task": str(meta["task"]), "robot": str(meta["robot"]),
                "velocity_term": meta["velocity_term"],
                "max_demo_s": max(len(a) for a in ds.actions) / ds.rate_hz,
                "step": step, "model": _to_cpu(model.state_dict()),
                "optimizer": _to_cpu(optimizer.state_dict()),
                "rng": {"torch": torch.get_rng_state(), "sampler": sampler.get_state()},
            })

        model.train()
        with log.open("a") as log_file:
            for step in range(start + 1, steps + 1):
                idx = torch.randint(len(ds), (cfg.batch_size,), generator=sampler)
                batch = {k: v.to(device) for k, v in ds.batch(idx.tolist()).items()}
                pred, mu, logvar = model(batch["state"], batch.get("images"), batch["actions"],
                                         batch["is_pad"])
                assert mu is not None and logvar is not None
                loss, parts = act_loss(pred, batch["actions"], batch["is_pad"], mu, logvar,
                                       cfg.kl_weight)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                torch.nn.utils.clip_grad_norm_(model.parameters(), cfg.grad_clip)
                optimizer.step()
                first_loss = parts["loss"] if first_loss is None else first_loss
                window.append(parts)
                if step % log_every == 0 or step == steps:
                    last = {k: float(np.mean([w[k] for w in window])) for k in parts}
                    window.clear()
                    log_file.write(json.dumps({"step": step, **last, "elapsed_s": round(
                        time.perf_counter() - started, 3)}) + "\n")
                    log_file.flush()
                    if progress:
                        _progress(step, steps, last["loss"], started)
                if save_every and step % save_every == 0 and step != steps:
                    checkpoint(step)
                    plot_losses(log, loss_plot_path(out))
        checkpoint(steps)
    plot_losses(log, loss_plot_path(out))
    wall = time.perf_counter() - started
    return {
        "ckpt": str(out), "log": str(log), "loss_plot": str(loss_plot_path(out)),
        "start_step": start, "steps": steps, "task": meta["task"], "robot": meta["robot"],
        "inputs": {"state": list(cfg.state_keys), "cameras": list(cfg.camera_keys)},
        "samples_per_s": cfg.batch_size * (steps - start) / wall if wall > 0 else None,
        "first_loss": first_loss, "final": last, "wall_seconds": wall,
        "steps_per_s": (steps - start) / wall if wall > 0 else None,
        "episodes": ds.episodes, "frames": len(ds), "config": cfg.to_dict(),
    }


class ACTPolicy:
    """A trained policy for deployment: `reset()` per episode, `act(obs)` per policy tick.

    `obs` maps frame keys to raw arrays (as recorded: radians, metres, uint8 HWC images);
    `act` returns the raw action vector, laid out as `action_slices` says. With temporal
    ensembling (the config's `ensemble_m`) the network is queried every tick; without it a
    chunk is executed open-loop and the network queried every k ticks.
    """

    def __init__(self, payload: dict[str, Any]):
        self.config = cfg = ACTConfig.from_dict(payload["config"])
        self.image_size: tuple[int, int] | None = (
            (int(payload["image_size"][0]), int(payload["image_size"][1]))
            if payload["image_size"] else None)
        self.camera_keys = cfg.camera_keys
        self.task = str(payload["task"])
        self.robot = str(payload["robot"])
        self.velocity_term = str(payload["velocity_term"])
        self.dataset = str(payload["dataset"])
        self.max_demo_s = float(payload["max_demo_s"])
        self.model = ACT(cfg, int(payload["state_dim"]), int(payload["action_dim"]),
                         self.image_size)
        self.model.load_state_dict(payload["model"])
        self.model.eval()
        self.stats = Stats.from_dict(payload["stats"])
        self.state_slices = _slices_from_list(payload["state_slices"])
        self.action_slices = _slices_from_list(payload["action_slices"])
        self.env_args: dict[str, Any] = json.loads(payload["env_args"])
        self.step = int(payload["step"])
        self.ensembler = (TemporalEnsembler(cfg.chunk, cfg.ensemble_m)
                          if cfg.ensemble_m is not None else None)
        self._queue: list[np.ndarray] = []

    @property
    def rate_hz(self) -> float:
        return float(self.env_args.get("env_kwargs", {}).get("record_hz", 20.0))

    @property
    def render_size(self) -> tuple[int, int] | None:
        """The size the demonstrations' cameras were rendered at (rollouts render so too)."""
        size = self.env_args.get("env_kwargs", {}).get("image_size")
        return (int(size[0]), int(size[1])) if self.camera_keys and size else None

    def reset(self) -> None:
        if self.ensembler is not None:
            self.ensembler.reset()
        self._queue.clear()

    def predict_chunk(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        """The raw (k, A) chunk the network predicts for `obs` (z = 0; no ensembling)."""
        state = np.concatenate([np.asarray(obs[k], dtype=np.float64).reshape(-1)
                                for k in self.state_slices])
        x = torch.from_numpy(self.stats.norm_state(state).astype(np.float32))[None]
        images = None
        if self.camera_keys:
            stack = resize_images(np.stack([np.asarray(obs[k]) for k in self.camera_keys]),
                                  self.image_size)
            images = torch.from_numpy(stack).permute(0, 3, 1, 2).float()[None]
        with torch.no_grad():
            pred, _, _ = self.model(x, images)
        return self.stats.unnorm_action(pred[0].double().numpy())

    def act(self, obs: dict[str, np.ndarray]) -> np.ndarray:
        if self.ensembler is not None:
            return self.ensembler.update(self.predict_chunk(obs))
        if not self._queue:
            self._queue = list(self.predict_chunk(obs))
        return self._queue.pop(0)

    def split(self, action: np.ndarray) -> dict[str, np.ndarray]:
        """The action vector as {action key: values}."""
        return {k: action[s] for k, s in self.action_slices.items()}


def load_policy(ckpt: str | Path) -> ACTPolicy:
    return ACTPolicy(load_checkpoint(ckpt))
