"""Heading frames, interpolation baselines and bone lengths."""

import math

import numpy as np
import torch

from posetriplet import skeleton
from posetriplet.hallucinator import geometry

from .helpers import clip


def test_heading_of_a_body_turned_by_a_known_yaw(demo_motion):
    pose = torch.from_numpy(clip(demo_motion, "walk")[:1]).double()
    before = geometry.heading(pose)
    turned = pose @ geometry.yaw_matrix(torch.tensor(0.7, dtype=torch.float64)).T
    diff = geometry.heading(turned) - before
    assert abs(math.remainder(float(diff) - 0.7, 2 * math.pi)) < 1e-9


def test_heading_frame_round_trip_and_facing_plus_x(demo_motion):
    w = torch.from_numpy(clip(demo_motion, "kick")[None, :20]).double()
    origin, rotation = geometry.heading_frame(w[:, -1])
    local = geometry.to_local(w, origin, rotation)
    assert torch.allclose(geometry.to_world(local, origin, rotation), w, atol=1e-9)
    # In its own heading frame the last pose faces +x, its root sits above the origin,
    # and heights are untouched.
    assert abs(float(geometry.heading(local[:, -1]))) < 1e-9
    assert torch.allclose(local[0, -1, skeleton.ROOT, :2], torch.zeros(2, dtype=torch.float64), atol=1e-9)
    assert torch.allclose(local[..., 2], w[..., 2])


def test_mirror_swaps_sides_and_is_an_involution(demo_motion):
    x = torch.from_numpy(clip(demo_motion, "walk")[:5])
    m = geometry.mirror(x)
    assert torch.allclose(geometry.mirror(m), x)
    l_hip, r_hip = skeleton.JOINT_INDEX["l_hip"], skeleton.JOINT_INDEX["r_hip"]
    assert torch.allclose(m[:, l_hip, 1], -x[:, r_hip, 1])


def test_interpolations_hit_their_ends():
    rng = np.random.default_rng(0)
    a, b, c = (torch.from_numpy(rng.normal(size=(2, 17, 3))) for _ in range(3))
    for gap in (1, 4):
        lin = geometry.lerp(b, c, gap)
        assert lin.shape == (2, gap, 17, 3)
        # One frame past the gap on either side is where the ends are.
        step = (c - b) / (gap + 1)
        assert torch.allclose(lin[:, 0], b + step) and torch.allclose(lin[:, -1], c - step)
    herm = geometry.hermite(a, b, c, 9)
    zero = geometry.zero_velocity(b, c, 9)
    assert torch.allclose(zero, b[:, None].expand_as(zero))
    # Unlike lerp, the Hermite curve depends on the frame before the last (the velocity).
    assert not torch.allclose(herm, geometry.lerp(b, c, 9))
    assert not torch.allclose(herm, geometry.hermite(b, b, c, 9))


def test_hermite_is_exact_on_constant_velocity():
    t = torch.arange(12, dtype=torch.float64)[:, None, None]
    line = (t * torch.tensor([0.03, -0.01, 0.0]) + torch.zeros(1, 17, 3)).unsqueeze(0)  # (1, 12, 17, 3)
    ctx, target = line[:, :3], line[:, 11]
    for fill in (geometry.hermite(ctx[:, -2], ctx[:, -1], target, 8), geometry.lerp(ctx[:, -1], target, 8)):
        assert torch.allclose(fill, line[:, 3:11], atol=1e-12)


def test_set_bone_lengths_gives_those_lengths_and_keeps_the_root(demo_motion):
    x = torch.from_numpy(clip(demo_motion, "punch")[:6]).double()
    want = torch.full((6, 16), 0.25, dtype=torch.float64)
    y = geometry.set_bone_lengths(x, want)
    assert torch.allclose(geometry.bone_lengths(y), want, atol=1e-9)
    assert torch.equal(y[:, skeleton.ROOT], x[:, skeleton.ROOT])
