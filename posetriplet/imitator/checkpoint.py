"""Policy checkpoints: weights, observation-normalisation statistics and the resolved config.

A checkpoint is one ``torch.save`` file holding a plain dict:

- ``format`` / ``version``: :data:`FORMAT`, :data:`VERSION` (a foreign file fails loudly);
- ``observation_dim`` / ``action_dim``: the sizes the networks were built for;
- ``network``: the :class:`~posetriplet.imitator.ppo.NetworkConfig` the weights belong to
  (a warm start rebuilds from this, not from the current profile);
- ``model``: the :class:`~posetriplet.imitator.ppo.ActorCritic` state dict (actor, critic, the
  observation normaliser (TorchRL ``ObservationNorm``) and its running statistics (TorchRL
  ``RunningValueNorm``: ``mean``, ``m2``, ``count``), which a warm start continues);
- ``obs_norm``: the normaliser's ``loc`` and ``scale`` and the statistics again, on their own, so
  a reader needs no network code to normalise observations (``(x - loc) / scale``);
- ``ppo``: the resolved PPO config of the run that wrote it; ``config``: the whole resolved run
  config (environment, humanoid, ...), as the caller passed it;
- ``optimizer``: the Adam state (optional), ``frames``: samples trained on so far, across warm
  starts; ``history``: per-batch training statistics; ``extra``: free-form JSON-able data.

Writes are atomic (:func:`posetriplet.store.atomic_path`), so a killed run never leaves half a
checkpoint behind.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch

from ..errors import InputError
from ..store import atomic_path

FORMAT = "posetriplet.ppo_checkpoint"
#: 2: TorchRL ``ObservationNorm`` + ``RunningValueNorm``. 1 (still read): the hand-written
#: normaliser (the same statistics, ``count``, ``mean``, ``m2``, inside the networks).
VERSION = 2
_REQUIRED = ("format", "version", "observation_dim", "action_dim", "network", "model", "obs_norm", "ppo")


@dataclass
class Checkpoint:
    """A loaded checkpoint (see the module docstring for the fields)."""

    model: Any
    observation_dim: int
    action_dim: int
    network: dict
    ppo: dict
    config: dict | None = None
    optimizer: dict | None = None
    frames: int = 0
    history: list = field(default_factory=list)
    extra: dict = field(default_factory=dict)
    path: str | None = None


def save_checkpoint(path: str | Path, model, *, ppo_config, config: dict | None = None,
                    optimizer: torch.optim.Optimizer | None = None, frames: int = 0,
                    history: list | None = None, extra: dict | None = None) -> Path:
    """Write ``model`` (an :class:`ActorCritic`) and its context to ``path`` atomically."""
    from ..config import to_dict

    path = Path(path)
    payload = {
        "format": FORMAT,
        "version": VERSION,
        "observation_dim": model.observation_dim,
        "action_dim": model.action_dim,
        "network": to_dict(model.network_config),
        "model": {k: v.detach().cpu() for k, v in model.state_dict().items()},
        "obs_norm": {"loc": model.observation_norm.loc.detach().cpu().clone(),
                     "scale": model.observation_norm.scale.detach().cpu().clone(),
                     **{k: v.detach().cpu().clone() for k, v in model.normalizer.state_dict().items()}},
        "ppo": to_dict(ppo_config) if dataclasses.is_dataclass(ppo_config) else dict(ppo_config),
        "config": config,
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "frames": int(frames),
        "history": list(history or []),
        "extra": dict(extra or {}),
    }
    with atomic_path(path) as tmp:
        torch.save(payload, tmp)
    return path


def load_checkpoint(path: str | Path, device: str | torch.device = "cpu") -> Checkpoint:
    """Read a checkpoint and rebuild its :class:`ActorCritic` on ``device``.

    Raises :class:`InputError` for a missing, foreign, newer or inconsistent file.
    """
    from ..config import from_dict
    from .ppo import build_actor_critic
    from .ppo_config import NetworkConfig

    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such policy checkpoint")
    try:
        data = torch.load(path, map_location="cpu", weights_only=False)
    except Exception as e:  # torch raises many types for a foreign or truncated file
        raise InputError(path, f"not a readable policy checkpoint ({type(e).__name__})")
    if not isinstance(data, dict) or data.get("format") != FORMAT:
        raise InputError(path, f"not a posetriplet policy checkpoint (format "
                               f"{data.get('format') if isinstance(data, dict) else type(data).__name__!r})")
    if int(data.get("version", 0)) > VERSION:
        raise InputError(path, f"checkpoint version {data['version']} is newer than this posetriplet "
                               f"reads (up to {VERSION})")
    missing = [k for k in _REQUIRED if k not in data]
    if missing:
        raise InputError(path, f"checkpoint lacks {', '.join(missing)}")
    network = from_dict(NetworkConfig, data["network"], f"{path}:network")
    model = build_actor_critic(int(data["observation_dim"]), int(data["action_dim"]), network)
    try:
        if int(data["version"]) < 2:
            _load_version_1(model, data["model"])
        else:
            model.load_state_dict(data["model"])
    except RuntimeError as e:
        raise InputError(path, f"checkpoint weights do not fit its own network ({str(e).splitlines()[0]})")
    for name, value in model.state_dict().items():
        if value.is_floating_point() and not torch.isfinite(value).all():
            raise InputError(path, f"checkpoint tensor {name!r} holds NaN or inf")
    return Checkpoint(
        model=model.to(device), observation_dim=int(data["observation_dim"]),
        action_dim=int(data["action_dim"]), network=data["network"], ppo=data["ppo"],
        config=data.get("config"), optimizer=data.get("optimizer"), frames=int(data.get("frames", 0)),
        history=list(data.get("history") or []), extra=dict(data.get("extra") or {}), path=str(path))


def _load_version_1(model, state: dict) -> None:
    """Load a version-1 state dict: the same weights under the same top-level keys, and the
    hand-written normaliser's ``count``/``mean``/``m2`` (Welford, the sum of squared deviations,
    as ``RunningValueNorm`` keeps them), from which the ``ObservationNorm`` is set."""
    own = {k: v for k, v in state.items() if k.startswith(("actor_net.1.", "actor_net.2.", "critic_net.1.",
                                                           "normalizer."))}
    # Only the modules' own keys: the actor's and critic's wrappers alias the same tensors.
    missing, unexpected = model.load_state_dict(own, strict=False)
    lost = [k for k in missing if k.startswith(("actor_net.", "critic_net.", "normalizer."))]
    if lost or unexpected:
        raise RuntimeError(f"version-1 weights do not fit: missing {lost[:3]}, unexpected {unexpected[:3]}")
    model.update_normalization(torch.empty(0, model.observation_dim))
