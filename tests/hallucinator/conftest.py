"""Tiny hallucinator fixtures: the demo mocap and a briefly trained small model."""

import pytest
import torch

from posetriplet.formats.demo import load_demo_mocap

from .helpers import tiny_config


@pytest.fixture(scope="session")
def demo_motion():
    """The demo mocap at 30 fps (a MotionSet of world joints_3d)."""
    return load_demo_mocap(fps=30)


@pytest.fixture(scope="session")
def tiny_model(demo_motion):
    """``(model, config, clips)``: the tiny delta model after a few steps on three clips."""
    from posetriplet.hallucinator.data import WindowSampler, clean_clips
    from posetriplet.hallucinator.train import build, train

    torch.set_num_threads(1)
    config = tiny_config()
    motion = demo_motion.select([demo_motion.index(n) for n in ("walk", "kick", "punch")])
    clips = clean_clips(motion, 30.0, 4)
    sampler = WindowSampler(clips, config.train, seed=0)
    model = build(config, sampler, "cpu")
    train(model, sampler, config, progress=False)
    return model, config, clips
