"""In-betweening and gap filling: known frames exact, seeds, edges, bad input."""

import numpy as np
import pytest
import torch

from posetriplet.errors import InputError
from posetriplet.hallucinator import geometry
from posetriplet.hallucinator.inference import fill_gaps, inbetween, missing_runs

from .helpers import clip


def gappy(demo_motion, name="punch", gaps=((10, 18), (30, 31), (40, 52))):
    x = clip(demo_motion, name)
    y = x.copy()
    for a, b in gaps:
        y[a:b] = np.nan
    return x, y


def test_known_frames_are_copied_exactly_and_gaps_filled(tiny_model, demo_motion):
    model, config, _ = tiny_model
    truth, holes = gappy(demo_motion)
    holes[25, 3, 1] = np.nan  # one NaN coordinate makes the whole frame missing
    filled, runs = fill_gaps(model, holes, config.train.context, config.train.gap_max)
    assert runs == [(10, 18), (25, 26), (30, 31), (40, 52)]
    known = np.isfinite(holes).all(axis=(1, 2))
    assert np.array_equal(filled[known], holes[known])  # bit for bit
    assert np.isfinite(filled).all()
    # The fill is motion, not garbage: within a body's reach of the truth.
    assert np.linalg.norm(filled[~known] - truth[~known], axis=-1).mean() < 0.5


def test_no_gap_means_no_change(tiny_model, demo_motion):
    model, config, _ = tiny_model
    x = clip(demo_motion, "walk")
    filled, runs = fill_gaps(model, x, config.train.context, config.train.gap_max)
    assert runs == [] and np.array_equal(filled, x)


def test_gap_near_the_start_uses_the_frames_there_are(tiny_model, demo_motion):
    model, config, _ = tiny_model
    _, holes = gappy(demo_motion, gaps=((1, 6),))  # one context frame only
    filled, _ = fill_gaps(model, holes, config.train.context, config.train.gap_max)
    assert np.isfinite(filled).all() and np.array_equal(filled[6:], holes[6:])


@pytest.mark.parametrize("gaps, problem", [
    (((0, 5),), "no known frame before them"),
    (((40, 65),), "no known frame after them"),
    (((10, 30),), "longer than the 12 frames"),
])
def test_edge_and_long_gaps_are_one_line_errors(tiny_model, demo_motion, gaps, problem):
    model, config, _ = tiny_model
    _, holes = gappy(demo_motion, gaps=gaps)
    with pytest.raises(InputError) as e:
        fill_gaps(model, holes, config.train.context, config.train.gap_max, "in.npz", "sequence 'punch'")
    message = str(e.value)
    assert problem in message and "in.npz" in message and "sequence 'punch'" in message
    assert "\n" not in message


def test_nan_only_wrong_shape_and_empty_input(tiny_model):
    model, config, _ = tiny_model
    c, g = config.train.context, config.train.gap_max
    with pytest.raises(InputError, match="every frame is missing"):
        fill_gaps(model, np.full((20, 17, 3), np.nan, np.float32), c, g)
    with pytest.raises(InputError, match=r"expected \(T, 17, 3\)"):
        fill_gaps(model, np.zeros((20, 16, 3), np.float32), c, g)
    with pytest.raises(InputError, match="zero-length"):
        fill_gaps(model, np.zeros((0, 17, 3), np.float32), c, g)


def test_seeded_noise_is_deterministic_and_diverse(tiny_model, demo_motion):
    model, config, _ = tiny_model
    x = clip(demo_motion, "kick")[None]
    ctx, target = x[:, :10], x[:, 21]

    def sample(seed, noise=1.0):
        return inbetween(model, ctx, target, 11, noise, torch.Generator().manual_seed(seed))

    assert np.array_equal(sample(3), sample(3))
    assert not np.array_equal(sample(3), sample(4))
    assert np.array_equal(inbetween(model, ctx, target, 11), inbetween(model, ctx, target, 11))


def test_bone_lengths_are_blended_between_the_ends(tiny_model, demo_motion):
    model, _, _ = tiny_model
    x = clip(demo_motion, "walk")[None]
    out = torch.from_numpy(inbetween(model, x[:, :10], x[:, 25], 15)).double()
    want = geometry.interpolated_bone_lengths(torch.from_numpy(x[:, 9]).double(),
                                              torch.from_numpy(x[:, 25]).double(), 15)
    assert torch.allclose(geometry.bone_lengths(out), want, atol=1e-5)


def test_missing_runs():
    x = np.zeros((8, 17, 3))
    x[[0, 3, 4, 7], 2] = np.nan
    assert missing_runs(x) == [(0, 1), (3, 5), (7, 8)]


def test_pose_residual_share_zero_keeps_the_base_pose(tiny_model, demo_motion):
    """With share 0 every joint moves with the learned root: the pose is the interpolation's."""
    from posetriplet import skeleton
    from posetriplet.hallucinator.inference import predict

    model, _, _ = tiny_model
    x = torch.from_numpy(clip(demo_motion, "kick")[None])
    ctx, target = x[:, :10], x[:, 22]
    with torch.no_grad():
        shrunk = predict(model, ctx, target, 12, keep_bone_lengths=False, pose_scale=0.0)
        full = predict(model, ctx, target, 12, keep_bone_lengths=False, pose_scale=1.0)
        origin, rotation = geometry.heading_frame(ctx[:, -1])
        local_ctx = geometry.to_local(ctx, origin, rotation)
        base = geometry.to_world(geometry.hermite(local_ctx[:, -2], local_ctx[:, -1],
                                                  geometry.to_local(target, origin, rotation), 12), origin, rotation)
    rel = lambda p: p - p[..., skeleton.ROOT:skeleton.ROOT + 1, :]  # noqa: E731
    assert torch.allclose(rel(shrunk), rel(base), atol=1e-5)
    assert torch.allclose(shrunk[..., skeleton.ROOT, :], full[..., skeleton.ROOT, :], atol=1e-6)
    assert not torch.allclose(rel(full), rel(base), atol=1e-4)
