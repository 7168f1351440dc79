"""Typed configuration: dataclass sections, YAML profiles, strict loading.

Each subsystem owns the dataclass of its section (next to the code it configures, one
docstring per field); :class:`Config` composes them. Profiles live in ``configs/``
(``smoke``, ``default``, ``paper``): a profile is a YAML mapping of section -> field ->
value that overrides the dataclass defaults, and may name a ``base`` profile to start
from. Unknown sections or fields fail loudly, with the closest known name.
"""

from __future__ import annotations

import dataclasses
import difflib
import typing
from dataclasses import dataclass, field
from pathlib import Path


import yaml

from .camera import CameraSamplerConfig, StudioRigConfig
from .detector import DetectorNoiseConfig
from .errors import InputError
from .estimator.config import EstimatorConfig, TrainConfig
from .hallucinator.config import HallucinatorConfig
from .imitator.ppo_config import ImitateConfig, PPOConfig
from .imitator.task_config import BootstrapConfig, ImitatorConfig
from .projector.config import ProjectConfig

CONFIG_DIR = Path(__file__).resolve().parent.parent / "configs"


@dataclass(frozen=True)
class PrepareConfig:
    """The ``prepare`` stage: demo mocap -> unlabeled 2D training store + 3D test store.

    The demo's "real" 2D is what a user's detector would give: the mocap seen by a fixed
    studio rig (``rig``), through a detector-like noise model (``detector``), keypoints,
    confidences and intrinsics only.
    """

    mocap: str = "data/deepmimic_h36m17.npz"
    """The demo mocap file (see ``data/README.md``)."""
    fps: float = 30.0
    """Frame rate every sequence is resampled to."""
    split: str = "time"
    """``time``: the first ``train_fraction`` of every clip is unlabeled training 2D and the
    rest is the test split (the paper's protocol: the same actions on both sides, no frame in
    both); ``clips``: the ``test_clips`` are held out whole."""
    train_fraction: float = 0.7
    """Share of every clip (from its start) that is training 2D, with ``split: time``."""
    test_clips: tuple[str, ...] = ("walk", "run", "jump", "kick", "punch", "walker_turn_left0")
    """Clips held out as the test split, with ``split: clips``."""
    rig: StudioRigConfig = field(default_factory=StudioRigConfig)
    """The fixed cameras every clip is seen from (training and test)."""
    detector: DetectorNoiseConfig = field(default_factory=DetectorNoiseConfig)
    """Noise of the 2D keypoints (training and test input)."""
    placement_offset: float = 0.5
    """Each clip is turned by a random yaw and placed within this many metres of the rig centre."""
    seed: int = 0
    """Seed of the placement and the detector noise."""


@dataclass(frozen=True)
class Config:
    """The whole resolved configuration of a run."""

    seed: int = 0
    """Seed of the imitator (PPO, its environments, rollouts). The other stages have their
    own: ``prepare.seed`` (the demo data), ``bootstrap.seed``, ``project.seed``, ``train.seed``
    (also the oracle's), ``hallucinate.train.seed`` and ``hallucinate.generate.seed``; another
    draw of the whole loop on the same data sets all but ``prepare.seed``."""
    camera: CameraSamplerConfig = field(default_factory=CameraSamplerConfig)
    prepare: PrepareConfig = field(default_factory=PrepareConfig)
    bootstrap: BootstrapConfig = field(default_factory=BootstrapConfig)
    ppo: PPOConfig = field(default_factory=PPOConfig)
    imitate: ImitateConfig = field(default_factory=ImitateConfig)
    imitator: ImitatorConfig = field(default_factory=ImitatorConfig)
    estimator: EstimatorConfig = field(default_factory=EstimatorConfig)
    train: TrainConfig = field(default_factory=TrainConfig)
    project: ProjectConfig = field(default_factory=ProjectConfig)
    hallucinate: HallucinatorConfig = field(default_factory=HallucinatorConfig)


def _closest(name: str, choices) -> str:
    match = difflib.get_close_matches(name, list(choices), n=1)
    return f" (did you mean {match[0]!r}?)" if match else ""


def from_dict(cls, data: dict | None, source: str = "config"):
    """Build dataclass ``cls`` from a (partial) mapping; unknown keys raise :class:`InputError`."""
    data = dict(data or {})
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls)}
    kwargs = {}
    for key, value in data.items():
        if key not in fields:
            raise InputError(source, f"unknown field {key!r} in {cls.__name__}{_closest(key, fields)}")
        hint = hints[key]
        if dataclasses.is_dataclass(hint):
            kwargs[key] = from_dict(hint, value, f"{source}.{key}")
        else:
            kwargs[key] = _coerce(value, hint, f"{source}.{key}")
    return cls(**kwargs)


def _coerce(value, hint, where):
    origin = typing.get_origin(hint)
    if origin is tuple and isinstance(value, (list, tuple)):
        return tuple(value)
    if hint is float and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    if hint in (int, float, str, bool) and not isinstance(value, hint):
        raise InputError(where, f"expected {hint.__name__}, got {value!r}")
    return value


def to_dict(config) -> dict:
    """A JSON/YAML-able dict of a config dataclass (tuples become lists)."""
    def clean(x):
        if isinstance(x, dict):
            return {k: clean(v) for k, v in x.items()}
        if isinstance(x, (list, tuple)):
            return [clean(v) for v in x]
        return x
    return clean(dataclasses.asdict(config))


def _deep_merge(base: dict, override: dict) -> dict:
    out = dict(base)
    for k, v in override.items():
        out[k] = _deep_merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def profile_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        return p
    return CONFIG_DIR / f"{name_or_path}.yaml"


def load_profile_dict(name_or_path: str | Path) -> dict:
    """The merged mapping of a profile and its ``base`` chain."""
    path = profile_path(name_or_path)
    if not path.is_file():
        known = sorted(p.stem for p in CONFIG_DIR.glob("*.yaml"))
        raise InputError(path, f"no such profile; known profiles: {', '.join(known)}")
    try:
        data = yaml.safe_load(path.read_text()) or {}
    except yaml.YAMLError as e:
        raise InputError(path, f"invalid YAML ({str(e).splitlines()[0]})")
    if not isinstance(data, dict):
        raise InputError(path, "a profile must be a mapping of sections")
    base = data.pop("base", None)
    return _deep_merge(load_profile_dict(base), data) if base else data


def load_config(profile: str | Path = "default", overrides: dict | None = None) -> Config:
    """Resolve a profile (plus optional overrides) into a validated :class:`Config`."""
    data = _deep_merge(load_profile_dict(profile), overrides or {})
    return from_dict(Config, data, str(profile_path(profile)))
