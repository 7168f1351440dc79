"""Training: deterministic given the seed, learns, both model kinds, GAN, warm start."""

import numpy as np
import pytest
import torch

from posetriplet.errors import InputError
from posetriplet.hallucinator.checkpoint import save_checkpoint
from posetriplet.hallucinator.data import WindowSampler, clean_clips
from posetriplet.hallucinator.jobs import train_model
from posetriplet.hallucinator.train import build, train

from .helpers import tiny_config


@pytest.fixture(scope="module")
def three_clips(demo_motion):
    return demo_motion.select([demo_motion.index(n) for n in ("walk", "kick", "punch")])


def run(motion, config):
    torch.set_num_threads(1)
    clips = clean_clips(motion, 30.0, 4)
    sampler = WindowSampler(clips, config.train, seed=[config.train.seed, 1])
    model = build(config, sampler, "cpu")
    return train(model, sampler, config, progress=False, log_every=1)


def test_training_is_deterministic_given_the_seed(three_clips):
    a, b = run(three_clips, tiny_config()), run(three_clips, tiny_config())
    c = run(three_clips, tiny_config(train={"seed": 1}))
    for (ka, va), (_, vb), (_, vc) in zip(a.model.state_dict().items(), b.model.state_dict().items(),
                                          c.model.state_dict().items()):
        assert torch.equal(va, vb), ka
    assert any(not torch.equal(va, vc) for va, vc in zip(a.model.state_dict().values(),
                                                         c.model.state_dict().values()))


def test_training_beats_its_starting_point_on_the_training_windows(three_clips):
    from posetriplet.hallucinator.evaluation import evaluate

    # An untrained model is its base interpolation (the output head starts at zero).
    config = tiny_config(model={"pose_residual": 1.0}, train={"steps": 80, "batch_size": 16, "gap_min": 8, "gap_max": 8, "lr": 3e-3,
                                "speed_range": [1.0, 1.0], "mirror_probability": 0.0, "reverse_probability": 0.0})
    result = run(three_clips, config)
    scores = evaluate(result.model, three_clips.split("joints_3d"), gaps=(8,), context=10)["8"]
    assert scores["model"]["mpjpe"] < 0.9 * scores["hermite"]["mpjpe"], scores


@pytest.mark.parametrize("kind", ["delta", "rmib"])
def test_both_kinds_train_with_the_discriminators(three_clips, kind):
    config = tiny_config(model={"kind": kind}, train={"adversarial_weight": 0.1, "discriminator_width": 8})
    result = run(three_clips, config)
    assert result.discriminators is not None and result.steps == 3
    assert all(np.isfinite(h["adversarial"]) and np.isfinite(h["critic"]) for h in result.history)


def test_warm_start_continues_from_a_checkpoint(three_clips, tmp_path):
    config = tiny_config()
    first = run(three_clips, config)
    ckpt = save_checkpoint(tmp_path / "h.pt", first.model, config, 30.0)
    result, _, summary = train_model(three_clips, tiny_config(train={"steps": 0}), init=ckpt, device="cpu",
                                     progress=False)
    assert summary["training"]["warm_start"] == str(ckpt)
    for k, v in first.model.state_dict().items():
        assert torch.equal(v, result.model.state_dict()[k]), k  # zero steps: the same weights
    with pytest.raises(InputError, match="does not match the configured model"):
        train_model(three_clips, tiny_config(model={"width": 32}), init=ckpt, device="cpu", progress=False)


def test_training_data_without_joints_3d(three_clips):
    from posetriplet.store import MotionSet

    no_3d = MotionSet(three_clips.names, three_clips.lengths, {}, {}, fps=30.0)
    with pytest.raises(InputError, match="no joints_3d"):
        train_model(no_3d, tiny_config(), device="cpu", progress=False, source="x.zarr")
