"""ACT (Zhao et al. 2023, "Action Chunking with Transformers"): a CVAE over action chunks.

Training: a transformer encoder reads [CLS, state, a_t … a_{t+k-1}] and gives the posterior
q(z | state, actions); the policy (transformer encoder over [z, state, image features] and a
decoder with k learned action queries) reconstructs the chunk. Loss: masked L1 + β·KL(q ‖ N(0, I)).
Inference: z = 0 (the prior's mean), and the chunks predicted at successive steps are averaged
per time step with exponential weights (temporal ensembling), which smooths the motion.

Differences from the reference implementation, kept on purpose:
- positional embeddings are added once at the input rather than to queries and keys in every
  layer (DETR style); at these sizes the difference is not measurable and stock
  `nn.Transformer*Layer`s can be used;
- the image backbone is a small strided conv net trained from scratch, not an ImageNet ResNet-18
  (torchvision and pretrained weights are not available here); `paper_config` sizes it like a
  ResNet-18's stages (64-128-256-512 channels), `cpu_config` (the default) is smaller and sees
  64×64 views;
- no "is_pad" head: padded steps are simply masked out of the L1 loss.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass, field, fields
from typing import Any

import numpy as np
import torch
from torch import nn

from acef.errors import InputError


@dataclass(frozen=True)
class ACTConfig:
    """Everything that defines a policy and its training; stored in every checkpoint.

    `state_keys` are low-dimensional frame keys concatenated into the state vector, and
    `camera_keys` image keys (`acef.learn.inputs` chooses both from the dataset: two cameras
    + qpos by default, as in the paper); `action_keys` are concatenated into the action.
    `image_size` (height, width) is the resolution the network sees, images being area-
    averaged down from the recorded size (None: as recorded).
    """

    state_keys: tuple[str, ...] = ("robot/qpos", "robot/gripper")
    camera_keys: tuple[str, ...] = ("camera/agentview", "camera/wrist")
    action_keys: tuple[str, ...] = ("action/q_target", "action/gripper")
    image_size: tuple[int, int] | None = (64, 64)
    chunk: int = 20
    d_model: int = 64
    n_heads: int = 4
    ff_dim: int = 256
    enc_layers: int = 2
    dec_layers: int = 2
    vae_layers: int = 2
    latent_dim: int = 16
    dropout: float = 0.1
    backbone_channels: tuple[int, ...] = (16, 32, 64, 64)
    kl_weight: float = 10.0
    lr: float = 3e-4
    backbone_lr: float = 3e-4
    weight_decay: float = 1e-4
    batch_size: int = 16
    grad_clip: float = 10.0
    ensemble_m: float | None = 0.01  # None: execute each chunk open-loop, query every k steps
    seed: int = 0

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> ACTConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(values) - known
        if unknown:
            raise InputError(f"unknown ACT config fields {sorted(unknown)}")
        out = dict(values)
        for key in ("state_keys", "camera_keys", "action_keys", "backbone_channels",
                    "image_size"):
            if out.get(key) is not None:
                out[key] = tuple(out[key])
        return cls(**out)


def cpu_config(**overrides: Any) -> ACTConfig:
    """The default, sized to train on a CPU: 64×64 views, a 4-stage conv backbone (4×4
    features per view), d_model 64, 2+2 layers, chunks of 1 s at 20 Hz, batch 16 (~80 ms a
    step on one core of the 2-core machine here, against ~170 ms at d_model 128)."""
    return ACTConfig(**overrides)


def tiny_config(**overrides: Any) -> ACTConfig:
    """Test size: 32×32 views, d_model 32, one layer each; learns little, runs in seconds."""
    base: dict[str, Any] = {
        "image_size": (32, 32), "chunk": 10, "d_model": 32, "n_heads": 4, "ff_dim": 64,
        "enc_layers": 1, "dec_layers": 1, "vae_layers": 1, "latent_dim": 8,
        "backbone_channels": (8, 16, 32), "lr": 1e-3, "backbone_lr": 1e-3, "batch_size": 8,
    }
    return ACTConfig(**{**base, **overrides})


def paper_config(**overrides: Any) -> ACTConfig:
    """The ACT paper's sizes (d_model 512, 4 encoder / 7 decoder layers, chunk 100, β = 10,
    lr 1e-5, batch 8) on the views as recorded, with a backbone sized like a ResNet-18's
    stages (64-128-256-512 channels). Needs a GPU to train in reasonable time."""
    base: dict[str, Any] = {
        "image_size": None, "chunk": 100, "d_model": 512, "n_heads": 8, "ff_dim": 3200,
        "enc_layers": 4, "dec_layers": 7, "vae_layers": 4, "latent_dim": 32,
        "backbone_channels": (64, 128, 256, 512), "lr": 1e-5, "backbone_lr": 1e-5,
        "batch_size": 8,
    }
    return ACTConfig(**{**base, **overrides})


CONFIGS = {"cpu": cpu_config, "tiny": tiny_config, "paper": paper_config}
DEFAULT_CONFIG = "cpu"


def make_config(name: str, **overrides: Any) -> ACTConfig:
    if name not in CONFIGS:
        raise InputError(f"unknown config '{name}'; valid: {', '.join(CONFIGS)}")
    return CONFIGS[name](**overrides)


def sinusoid(n: int, d: int) -> torch.Tensor:
    """(n, d) fixed sinusoidal position table (Vaswani et al.)."""
    pos = torch.arange(n, dtype=torch.float32)[:, None]
    freq = torch.exp(torch.arange(0, d, 2, dtype=torch.float32) * (-math.log(10000.0) / d))
    table = torch.zeros(n, d)
    table[:, 0::2] = torch.sin(pos * freq)
    table[:, 1::2] = torch.cos(pos * freq[: d // 2])
    return table


class ConvBackbone(nn.Module):
    """Strided 3×3 conv blocks (conv, GroupNorm, ReLU), each halving the resolution.

    Input uint8-range images (B, 3, H, W) as floats in [0, 255]; output a feature map.
    """

    def __init__(self, channels: tuple[int, ...]):
        super().__init__()
        layers: list[nn.Module] = []
        c_in = 3
        for c in channels:
            layers += [nn.Conv2d(c_in, c, 3, stride=2, padding=1), nn.GroupNorm(min(8, c), c),
                       nn.ReLU()]
            c_in = c
        self.net = nn.Sequential(*layers)
        self.out_channels = c_in

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        return self.net(images / 127.5 - 1.0)


def _encoder(cfg: ACTConfig, layers: int) -> nn.TransformerEncoder:
    layer = nn.TransformerEncoderLayer(cfg.d_model, cfg.n_heads, cfg.ff_dim, cfg.dropout,
                                       batch_first=True)
    return nn.TransformerEncoder(layer, layers, enable_nested_tensor=False)


class ACT(nn.Module):
    """The network. Works in normalised units: states and actions are z-scored by the caller."""

    def __init__(self, cfg: ACTConfig, state_dim: int, action_dim: int,
                 image_size: tuple[int, int] | None = None):
        super().__init__()
        if state_dim <= 0:
            raise ValueError("ACT needs at least one state key (e.g. robot/qpos)")
        if cfg.camera_keys and image_size is None:
            raise ValueError("camera keys given but no image size")
        self.cfg = cfg
        d = cfg.d_model
        # CVAE encoder (training only)
        self.vae_cls = nn.Parameter(torch.zeros(1, 1, d))
        self.vae_state = nn.Linear(state_dim, d)
        self.vae_action = nn.Linear(action_dim, d)
        self.vae_encoder = _encoder(cfg, cfg.vae_layers)
        self.register_buffer("vae_pos", sinusoid(cfg.chunk + 2, d)[None], persistent=False)
        self.latent_out = nn.Linear(d, 2 * cfg.latent_dim)
        # policy
        self.latent_in = nn.Linear(cfg.latent_dim, d)
        self.state_in = nn.Linear(state_dim, d)
        self.token_pos = nn.Parameter(torch.zeros(1, 2, d))
        self.backbone: ConvBackbone | None = None
        if cfg.camera_keys:
            assert image_size is not None
            self.backbone = ConvBackbone(cfg.backbone_channels)
            self.image_proj = nn.Conv2d(self.backbone.out_channels, d, 1)
            with torch.no_grad():
                fmap = self.backbone(torch.zeros(1, 3, *image_size))
            tokens = len(cfg.camera_keys) * fmap.shape[2] * fmap.shape[3]
            self.image_pos = nn.Parameter(torch.randn(1, tokens, d) * 0.02)
        self.encoder = _encoder(cfg, cfg.enc_layers)
        dec_layer = nn.TransformerDecoderLayer(d, cfg.n_heads, cfg.ff_dim, cfg.dropout,
                                               batch_first=True)
        self.decoder = nn.TransformerDecoder(dec_layer, cfg.dec_layers)
        self.queries = nn.Parameter(torch.randn(1, cfg.chunk, d) * 0.02)
        self.action_head = nn.Linear(d, action_dim)

    def posterior(self, state: torch.Tensor, actions: torch.Tensor, is_pad: torch.Tensor
                  ) -> tuple[torch.Tensor, torch.Tensor]:
        """(mu, logvar) of q(z | state, action chunk); padded actions are masked out."""
        b = state.shape[0]
        tokens = torch.cat([self.vae_cls.expand(b, -1, -1), self.vae_state(state)[:, None],
                            self.vae_action(actions)], dim=1) + self.vae_pos
        mask = torch.cat([torch.zeros(b, 2, dtype=torch.bool, device=state.device), is_pad], 1)
        out = self.vae_encoder(tokens, src_key_padding_mask=mask)
        mu, logvar = self.latent_out(out[:, 0]).chunk(2, dim=-1)
        return mu, logvar

    def forward(self, state: torch.Tensor, images: torch.Tensor | None = None,
                actions: torch.Tensor | None = None, is_pad: torch.Tensor | None = None
                ) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor | None]:
        """Predicted chunk (B, k, A), and (mu, logvar) when `actions` are given (training).

        `images` is (B, n_cameras, 3, H, W) in [0, 255].
        """
        b = state.shape[0]
        mu = logvar = None
        if actions is not None:
            pad = is_pad if is_pad is not None else torch.zeros(
                actions.shape[:2], dtype=torch.bool, device=actions.device)
            mu, logvar = self.posterior(state, actions, pad)
            z = mu + torch.randn_like(mu) * torch.exp(0.5 * logvar)
        else:
            z = torch.zeros(b, self.cfg.latent_dim, device=state.device)
        tokens = [torch.stack([self.latent_in(z), self.state_in(state)], dim=1) + self.token_pos]
        if self.backbone is not None:
            if images is None:
                raise ValueError("this policy needs camera images")
            n_cam = images.shape[1]
            fmap = self.image_proj(self.backbone(images.flatten(0, 1)))  # (B·n, d, h, w)
            fmap = fmap.flatten(2).transpose(1, 2)  # (B·n, h·w, d)
            tokens.append(fmap.reshape(b, n_cam * fmap.shape[1], -1) + self.image_pos)
        memory = self.encoder(torch.cat(tokens, dim=1))
        out = self.decoder(self.queries.expand(b, -1, -1), memory)
        return self.action_head(out), mu, logvar


def act_loss(pred: torch.Tensor, target: torch.Tensor, is_pad: torch.Tensor,
             mu: torch.Tensor, logvar: torch.Tensor, kl_weight: float
             ) -> tuple[torch.Tensor, dict[str, float]]:
    """Masked L1 (mean over real steps and action dims) + β·KL (summed over z, batch mean)."""
    valid = (~is_pad).unsqueeze(-1).to(pred.dtype)
    l1 = (nn.functional.l1_loss(pred, target, reduction="none") * valid).sum() / (
        valid.sum() * pred.shape[-1]).clamp_min(1.0)
    kl = (-0.5 * (1 + logvar - mu.pow(2) - logvar.exp())).sum(-1).mean()
    loss = l1 + kl_weight * kl
    return loss, {"loss": loss.item(), "l1": l1.item(), "kl": kl.item()}


@dataclass
class TemporalEnsembler:
    """ACT's temporal ensembling: the action for step t is the weighted mean of every chunk
    predicted for t so far, weight exp(−m·i) with i = 0 for the oldest prediction.

    (ACT weights old predictions most: a small m keeps the executed trajectory smooth, while
    newer predictions still pull it towards what the current observation says.)
    """

    chunk: int
    m: float = 0.01
    _chunks: deque = field(default_factory=deque)
    _t: int = 0

    def reset(self) -> None:
        self._chunks.clear()
        self._t = 0

    def update(self, chunk: np.ndarray) -> np.ndarray:
        """Add the chunk predicted at this step (k, A); return this step's action (A,)."""
        self._chunks.append((self._t, np.asarray(chunk)))
        while self._chunks and self._chunks[0][0] + self.chunk <= self._t:
            self._chunks.popleft()
        preds = np.stack([c[self._t - start] for start, c in self._chunks])  # oldest first
        weights = np.exp(-self.m * np.arange(len(preds)))
        self._t += 1
        return (weights[:, None] * preds).sum(0) / weights.sum()
