"""Shared helpers of the hallucinator tests."""

import numpy as np

from posetriplet.config import from_dict
from posetriplet.hallucinator.config import HallucinatorConfig

TINY = {"model": {"width": 16, "heads": 2, "feedforward": 32, "encoder_width": 8, "noise_dim": 4},
        "train": {"steps": 3, "batch_size": 8, "gap_max": 12, "diversity_samples": 2},
        "generate": {"num_sequences": 3, "sequence_frames": 40, "key_interval": 10}}


def tiny_config(**sections) -> HallucinatorConfig:
    """The tiny config with ``sections`` (``model={...}``, ``train={...}``) merged in."""
    data = {k: dict(v) for k, v in TINY.items()}
    for key, value in sections.items():
        data.setdefault(key, {}).update(value)
    return from_dict(HallucinatorConfig, data)


def clip(motion, name) -> np.ndarray:
    """One demo clip's world joints, float32 (T, 17, 3)."""
    return np.array(motion.sequence(name)["joints_3d"], dtype=np.float32)
