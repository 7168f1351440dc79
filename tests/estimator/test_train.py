import numpy as np
import pytest
import torch
from torch.optim.optimizer import register_optimizer_step_post_hook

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


def tiny_run(walk, seed=0, steps=30, averaging=0.0, warm_started=False, steps_factor=1.0):
    est = EstimatorConfig(filter_widths=(3, 3), channels=32)
    cfg = TrainConfig(steps=steps, batch_size=64, lr=3e-3, seed=seed, decay_every=10, num_threads=1,
                      warm_start_averaging=averaging, warm_start_steps_factor=steps_factor)
    model = build_model(est, ProjectedWindowSampler.from_motion(walk, 9, seed=[seed, 1]), seed)
    result = train(model, ProjectedWindowSampler.from_motion(walk, 9, seed=[seed, 2]), cfg, progress=False,
                   log_every=5, warm_started=warm_started)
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


def test_a_warm_started_run_returns_the_moving_average_of_its_iterates(walk):
    # The averaged run takes the same steps as the plain one; its result is the exponential
    # moving average of those iterates (weights and batch-norm statistics), not the last one.
    # A run from scratch with the same setting does not average.
    iterates = []

    def record(optimizer, *_):
        model_params = optimizer.param_groups[0]["params"]
        iterates.append([p.detach().clone() for p in model_params])

    handle = register_optimizer_step_post_hook(record)
    try:
        plain = tiny_run(walk, steps=6)
    finally:
        handle.remove()
    averaged = tiny_run(walk, steps=6, averaging=1 / 3, warm_started=True)  # decay 1 - 1 / (6 / 3) = 0.5
    from_scratch = tiny_run(walk, steps=6, averaging=1 / 3)
    assert len(iterates) == 6
    expected = iterates[0]
    for step in iterates[1:]:
        expected = [0.5 * e + 0.5 * x for e, x in zip(expected, step)]
    last = list(plain.model.parameters())
    for got, want, final in zip(averaged.model.parameters(), expected, last):
        torch.testing.assert_close(got, want)
    assert any(not torch.allclose(got, final) for got, final in zip(averaged.model.parameters(), last))
    for got, final in zip(from_scratch.model.parameters(), last):
        torch.testing.assert_close(got, final, rtol=0, atol=0)
    with pytest.raises(InputError, match="warm_start_averaging"):
        TrainConfig(warm_start_averaging=1.5)
    assert TrainConfig(steps=2000, warm_start_averaging=0.25).warm_start_averaging_decay == pytest.approx(0.998)


def test_a_warm_started_run_trains_the_step_factor_times_the_steps(walk):
    # A warm-started run with factor 1.5 is the plain run of 1.5x the steps, to the bit; a run
    # from scratch ignores the factor.
    longer = tiny_run(walk, steps=6, warm_started=True, steps_factor=1.5)
    plain = tiny_run(walk, steps=9)
    from_scratch = tiny_run(walk, steps=6, steps_factor=1.5)
    assert longer.steps == 9 and from_scratch.steps == 6
    for got, want in zip(longer.model.state_dict().values(), plain.model.state_dict().values()):
        torch.testing.assert_close(got, want, rtol=0, atol=0)
    config = TrainConfig(steps=2000, warm_start_averaging=0.25, warm_start_steps_factor=1.5).warm_started()
    assert config.steps == 3000 and config.warm_start_averaging_decay == pytest.approx(1 - 1 / 750)
    for bad in (0, -1.0, "2"):
        with pytest.raises(InputError, match="warm_start_steps_factor"):
            TrainConfig(warm_start_steps_factor=bad)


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


def test_reprojection_loss_is_zero_on_the_rays_and_masked_by_confidence():
    from posetriplet.estimator.train import reprojection_loss

    joints = torch.tensor(np.random.default_rng(0).uniform([-1, -1, 4], [1, 1, 6], (3, 17, 3)), dtype=torch.float32)
    slopes = joints[..., :2] / joints[..., 2:]
    confidence = torch.ones(3, 17)
    assert float(reprojection_loss(joints, slopes, confidence)) < 1e-6
    off = slopes.clone()
    off[:, 4, 0] += 0.01  # one joint 1/100 of a ray slope off: ~5 cm at 5 m
    loss = float(reprojection_loss(joints, off, confidence))
    expected = float((0.01 * joints[:, 0, 2]).sum() / 51)
    assert loss == pytest.approx(expected, rel=1e-4)
    masked = confidence.clone()
    masked[:, 4] = 0.0
    assert float(reprojection_loss(joints, off, masked)) < 1e-6


def test_novel_views_turn_about_the_vertical_through_the_root():
    from posetriplet.estimator.novel_view import PoseDiscriminator, normalize_pose_2d, turn_about_vertical

    rng = np.random.default_rng(1)
    joints = torch.tensor(rng.normal([0, 0, 5], 0.3, (4, 17, 3)), dtype=torch.float32)
    turned = turn_about_vertical(joints, torch.full((4,), np.pi / 3))
    torch.testing.assert_close(turned[:, 0], joints[:, 0])
    torch.testing.assert_close(torch.linalg.norm(turned - turned[:, :1], dim=-1),
                               torch.linalg.norm(joints - joints[:, :1], dim=-1))
    torch.testing.assert_close(turned[..., 1], joints[..., 1])  # heights are kept
    half = turn_about_vertical(joints, torch.full((4,), np.pi))
    torch.testing.assert_close(half[..., 0] - half[:, :1, 0], -(joints[..., 0] - joints[:, :1, 0]))
    flat = normalize_pose_2d(joints[..., :2] / joints[..., 2:])
    assert flat.shape == (4, 34)
    torch.testing.assert_close(normalize_pose_2d(3.0 * (joints[..., :2] / joints[..., 2:]) + 0.2), flat)
    assert PoseDiscriminator(16)(joints[..., :2]).shape == (4,)


def test_semi_supervised_training_logs_and_lowers_its_terms(walk):
    from posetriplet.estimator.data import UnlabeledWindowSampler
    from posetriplet.views import view_motion
    from posetriplet.camera import CameraSampler

    est = EstimatorConfig(filter_widths=(3, 3), channels=32)
    cfg = TrainConfig(steps=40, batch_size=32, lr=3e-3, seed=0, decay_every=10, num_threads=1,
                      unlabeled_batch_size=16, novel_view_weight=0.1)
    real = view_motion(walk, CameraSampler(seed=3), 1, keep_3d=False)
    model = build_model(est, ProjectedWindowSampler.from_motion(walk, 9, seed=[0, 1]), 0)
    result = train(model, ProjectedWindowSampler.from_motion(walk, 9, seed=[0, 2]), cfg, progress=False,
                   log_every=10, unlabeled=UnlabeledWindowSampler.from_motion(real, 9, seed=4))
    first, last = result.history[0], result.history[-1]
    for key in ("loss_reprojection", "loss_bone", "loss_novel_view", "loss_critic"):
        assert key in last and np.isfinite(last[key]) and first[key] > 0
    assert last["loss_reprojection"] < first["loss_reprojection"]
    assert last["loss_bone"] < first["loss_bone"]


def test_balanced_windows_draw_every_group_equally_often():
    frames = np.zeros((1010, 17, 2), np.float32)
    points = np.zeros((1010, 17, 3), np.float32)
    points[:10, 0, 0] = 1.0  # the small group's frames are marked
    sampler = WindowSampler(frames, points, [10, 500, 500], 3, seed=0, group_frames=[10, 1000])
    _, centre = sampler.sample(4000)
    share = float((centre[:, 0, 0] == 1.0).mean())
    assert 0.45 < share < 0.55
    plain = WindowSampler(frames, points, [10, 500, 500], 3, seed=0)
    assert float((plain.sample(4000)[1][:, 0, 0] == 1.0).mean()) < 0.03
    with pytest.raises(ValueError, match="partition"):
        WindowSampler(frames, points, [10, 1000], 3, group_frames=[10, 999])
