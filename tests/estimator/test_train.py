import numpy as np
import pytest
import torch

from posetriplet.errors import InputError
from posetriplet.estimator.checkpoint import load_checkpoint, save_checkpoint
from posetriplet.estimator.config import EstimatorConfig, TrainConfig
from posetriplet.estimator.data import WindowSampler, fit_normalization, flip_keypoints, window_indices
from posetriplet.estimator.inference import estimate
from posetriplet.estimator.train import build_model, pose_loss, train, trajectory_loss
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.skeleton import FLIP_PERMUTATION
from posetriplet.projector.heuristic import ProjectedWindowSampler


def test_trajectory_loss_weighs_errors_by_inverse_depth():
    target = torch.tensor([[0.0, 0.0, 5.0], [0.0, 0.0, 10.0]])
    pred = target + torch.tensor([[0.1, 0.0, 0.0], [0.0, 0.0, -0.2]])
    # 0.1 m at 5 m and 0.2 m at 10 m cost the same: 0.02 each.
    torch.testing.assert_close(trajectory_loss(pred, target), torch.tensor(0.02))
    torch.testing.assert_close(trajectory_loss(pred[1:], target[1:]), trajectory_loss(pred[:1], target[:1]))


def test_pose_losses():
    a = torch.zeros(2, 17, 3)
    b = torch.zeros(2, 17, 3)
    b[:, 1] = torch.tensor([0.3, 0.4, 0.0])  # 0.5 m on one joint of 17
    torch.testing.assert_close(pose_loss(a, b, "mpjpe"), torch.tensor(0.5 / 17))
    torch.testing.assert_close(pose_loss(a, b, "mse"), torch.tensor(0.25 / 17))
    with pytest.raises(ValueError):
        pose_loss(a, b, "l7")


def test_windows_replicate_sequence_edges():
    offsets = np.array([0, 4, 10])
    idx = window_indices(offsets, np.array([0, 5, 9]), 5)
    np.testing.assert_array_equal(idx, [[0, 0, 0, 1, 2], [4, 4, 5, 6, 7], [7, 8, 9, 9, 9]])


def test_normalization_commutes_with_flip():
    rng = np.random.default_rng(0)
    x = rng.normal(loc=0.05, scale=0.1, size=(200, 17, 2))
    mean, std, depth = fit_normalization(x, np.full(200, 4.0))
    np.testing.assert_allclose(flip_keypoints(mean[None])[0], mean, atol=1e-6)
    np.testing.assert_allclose(std[FLIP_PERMUTATION], std, atol=1e-6)
    assert depth == 4.0


@pytest.fixture(scope="module")
def walk():
    motion = load_demo_mocap()
    return motion.select([motion.index("walk"), motion.index("walker_turn_left1")])


def tiny_run(walk, seed=0, steps=30):
    est = EstimatorConfig(filter_widths=(3, 3), channels=32)
    cfg = TrainConfig(steps=steps, batch_size=64, lr=3e-3, seed=seed, decay_every=10, num_threads=1)
    model = build_model(est, ProjectedWindowSampler.from_motion(walk, 9, seed=[seed, 1]), seed)
    result = train(model, ProjectedWindowSampler.from_motion(walk, 9, seed=[seed, 2]), cfg, progress=False,
                   log_every=5)
    return result


def test_training_reduces_the_loss_and_is_deterministic(walk):
    a = tiny_run(walk)
    b = tiny_run(walk)
    losses = [h["loss"] for h in a.history]
    assert losses[-1] < 0.5 * losses[0]
    assert [h["loss"] for h in b.history] == losses
    for pa, pb in zip(a.model.state_dict().values(), b.model.state_dict().values()):
        torch.testing.assert_close(pa, pb, rtol=0, atol=0)
    c = tiny_run(walk, seed=1, steps=5)
    assert c.history[0]["loss"] != losses[0]


def test_checkpoint_round_trip(tmp_path, walk):
    model = tiny_run(walk, steps=3).model
    path = save_checkpoint(tmp_path / "m.pt", model, {"train": {"steps": 3}}, round=2, history=[{"step": 1}])
    loaded, payload = load_checkpoint(path, device="cpu")
    assert payload["round"] == 2 and payload["config"]["train"]["steps"] == 3
    assert payload["normalization"]["kind"] == "ray_slopes"
    x = np.random.default_rng(0).normal(scale=0.1, size=(12, 17, 2)).astype(np.float32)
    np.testing.assert_array_equal(estimate(model, x), estimate(loaded, x))
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="junk.pt: not a readable torch checkpoint"):
        load_checkpoint(tmp_path / "junk.pt")
    torch.save({"something": 1}, tmp_path / "other.pt")
    with pytest.raises(InputError, match="not a posetriplet estimator checkpoint"):
        load_checkpoint(tmp_path / "other.pt")
    with pytest.raises(InputError, match="no such checkpoint"):
        load_checkpoint(tmp_path / "missing.pt")


def test_pair_sampler_needs_camera_frame_targets(walk):
    with pytest.raises(InputError, match="joints_3d_camera"):
        WindowSampler.from_motion(walk, 9, source="pairs.zarr")
