"""Hallucinator checkpoints: one ``torch.save`` dict, written atomically.

Keys:

- ``format``: ``"posetriplet.hallucinator"``, ``format_version``: 1;
- ``state_dict``: the in-betweening model's weights and buffers (its normalisation
  included); ``discriminator_state_dict``: the critics' (``None`` without adversarial
  training), so a warm start continues the GAN where it stopped;
- ``normalization``: the model's normalisation in plain form (``kind``, per-coordinate
  ``pose_mean`` / ``pose_std`` of heading-frame poses, ``residual_std``);
- ``config``: the resolved ``hallucinate`` section (``config["hallucinate"]``) and whatever
  the caller adds; ``fps``: the frame rate the model was trained at; ``round``: the
  PoseTriplet round (``None`` outside the loop);
- ``history``: the training log; ``extra``: free-form (provenance, evaluation).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import torch

from ..config import from_dict, to_dict
from ..errors import InputError
from ..store import atomic_path
from .config import HallucinatorConfig

FORMAT = "posetriplet.hallucinator"
FORMAT_VERSION = 1


@dataclass
class Checkpoint:
    model: torch.nn.Module
    config: HallucinatorConfig
    """The configuration the model was built and trained with."""
    fps: float
    payload: dict
    """The whole stored dict."""


def save_checkpoint(path: str | Path, model, config: HallucinatorConfig, fps: float, *, discriminators=None,
                    round: int | None = None, history: list | None = None, extra: dict | None = None) -> Path:
    path = Path(path)
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "discriminator_state_dict": None if discriminators is None else
        {k: v.detach().cpu() for k, v in discriminators.state_dict().items()},
        "normalization": model.normalization(),
        "config": {"hallucinate": to_dict(config)},
        "fps": float(fps),
        "round": round,
        "history": list(history or []),
        "extra": dict(extra or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path: str | Path, device=None) -> Checkpoint:
    """The model (eval mode, on ``device`` or the default device), its config and the dict."""
    from .models import build_model
    from .train import default_device

    path = Path(path)
    if not path.exists():
        raise InputError(path, "no such checkpoint")
    if not path.is_file():
        raise InputError(path, "is a directory, expected a hallucinator checkpoint (.pt)")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for foreign or truncated files
        raise InputError(path, f"not a readable torch checkpoint ({type(e).__name__})")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InputError(path, "not a posetriplet hallucinator checkpoint")
    if int(payload.get("format_version", 0)) > FORMAT_VERSION:
        raise InputError(path, f"checkpoint format version {payload['format_version']} is newer than "
                               f"this posetriplet reads (up to {FORMAT_VERSION})")
    try:
        config = from_dict(HallucinatorConfig, payload["config"]["hallucinate"], f"{path}:hallucinate")
        model = build_model(config.model, config.train.target_noise)
        model.load_state_dict(payload["state_dict"])
    except (KeyError, TypeError, ValueError, RuntimeError) as e:
        raise InputError(path, f"weights do not fit the stored architecture ({str(e).splitlines()[0]})")
    return Checkpoint(model.to(device or default_device()).eval(), config, float(payload.get("fps", 30.0)), payload)


def load_discriminators(checkpoint: Checkpoint, config: HallucinatorConfig, device=None):
    """The stored critics when the checkpoint has them and ``config`` trains adversarially with
    the same sizes; else ``None`` (fresh critics are built)."""
    from .train import build_discriminators

    state = checkpoint.payload.get("discriminator_state_dict")
    if state is None or config.train.adversarial_weight <= 0:
        return None
    critics = build_discriminators(config, device)
    try:
        critics.load_state_dict(state)
    except RuntimeError:
        return None  # other critic sizes: start them afresh, the generator still warm-starts
    return critics
