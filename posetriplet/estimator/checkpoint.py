"""Estimator checkpoints: one ``torch.save`` dict, written atomically.

Keys:

- ``format``: ``"posetriplet.estimator"``, ``format_version``: 1;
- ``state_dict``: weights and buffers (the input normalisation buffers included);
- ``normalization``: the same input normalisation in plain form (``kind`` =
  ``"ray_slopes"``, per-joint ``mean`` / ``std`` of ``(x/z, y/z)``, ``reference_depth``),
  for readers that do not build the model;
- ``config``: the resolved configuration (``estimator`` and ``train`` sections, plus
  whatever the caller adds), ``round``: the PoseTriplet round (``None`` outside the loop);
- ``history``: the training log; ``extra``: free-form (e.g. evaluation results).
"""

from __future__ import annotations

from pathlib import Path

import torch

from ..config import from_dict, to_dict
from ..errors import InputError
from ..store import atomic_path
from .config import EstimatorConfig
from .model import TemporalModel

FORMAT = "posetriplet.estimator"
FORMAT_VERSION = 1


def save_checkpoint(path: str | Path, model: TemporalModel, config: dict | None = None, round: int | None = None,
                    history: list | None = None, extra: dict | None = None) -> Path:
    path = Path(path)
    config = dict(config or {})
    config.setdefault("estimator", to_dict(model.config))
    payload = {
        "format": FORMAT,
        "format_version": FORMAT_VERSION,
        "state_dict": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "normalization": model.normalization(),
        "config": config,
        "round": round,
        "history": list(history or []),
        "extra": dict(extra or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path: str | Path, device=None) -> tuple[TemporalModel, dict]:
    """The model (eval mode, on ``device`` or the default device) and the checkpoint dict."""
    from .train import default_device

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such checkpoint")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as e:  # torch raises many types for foreign files
        raise InputError(path, f"not a readable torch checkpoint ({type(e).__name__})")
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise InputError(path, "not a posetriplet estimator checkpoint")
    if int(payload.get("format_version", 0)) > FORMAT_VERSION:
        raise InputError(path, f"checkpoint format version {payload['format_version']} is newer than "
                               f"this posetriplet reads (up to {FORMAT_VERSION})")
    config = from_dict(EstimatorConfig, payload["config"].get("estimator"), f"{path}:estimator")
    model = TemporalModel(config)
    try:
        model.load_state_dict(payload["state_dict"])
    except RuntimeError as e:
        raise InputError(path, f"weights do not fit the stored architecture ({str(e).splitlines()[0]})")
    return model.to(device or default_device()).eval(), payload
