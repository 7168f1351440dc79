import numpy as np
import pytest
import torch

from posetriplet.estimator.config import EstimatorConfig
from posetriplet.estimator.model import TemporalModel


def random_model(widths=(3, 3, 3), channels=32, seed=0):
    """A model in eval mode with non-trivial batch-norm statistics and trajectory head."""
    torch.manual_seed(seed)
    model = TemporalModel(EstimatorConfig(filter_widths=widths, channels=channels))
    for bn in (model.expand_bn, *model.temporal_bn, *model.pointwise_bn):
        bn.running_mean.normal_(std=0.3)
        bn.running_var.uniform_(0.5, 2.0)
        bn.weight.data.uniform_(0.5, 1.5)
        bn.bias.data.normal_(std=0.1)
    torch.nn.init.normal_(model.root_head.weight, std=0.05)
    model.set_normalization(np.zeros((17, 2)), np.full((17, 2), 0.1), 5.0)
    return model.eval()


@pytest.mark.parametrize("widths,rf", [((3, 3, 3), 27), ((3, 3, 3, 3), 81), ((3,) * 5, 243), ((5, 3), 15)])
def test_receptive_field_is_product_of_widths(widths, rf):
    model = TemporalModel(EstimatorConfig(filter_widths=widths, channels=8))
    assert model.receptive_field == rf == EstimatorConfig(filter_widths=widths).receptive_field
    pose, root = model.eval()(torch.zeros(1, rf + 4, 17, 2))
    assert pose.shape == (1, 5, 17, 3) and root.shape == (1, 5, 3)


def test_output_depends_on_exactly_the_receptive_field():
    model = random_model((3, 3))
    rf = model.receptive_field  # 9
    x = torch.randn(1, 30, 17, 2) * 0.1
    base, _ = model(x)
    t = 10  # output t sees input frames t .. t + rf - 1
    for frame, inside in [(t - 1, False), (t, True), (t + rf - 1, True), (t + rf, False)]:
        y = x.clone()
        y[0, frame] += 1.0
        changed = (model(y)[0][0, t] - base[0, t]).abs().max() > 1e-6
        assert bool(changed) == inside, frame


@pytest.mark.parametrize("widths", [(3, 3, 3), (3, 3, 3, 3), (5, 3)])
def test_window_form_equals_full_sequence_form(widths):
    model = random_model(widths)
    rf = model.receptive_field
    x = torch.randn(2, rf + 7, 17, 2) * 0.1
    pose, root = model(x)
    windows = x.unfold(1, rf, 1).permute(0, 1, 4, 2, 3).reshape(-1, rf, 17, 2)
    pose_w, root_w = model.forward_window(windows)
    torch.testing.assert_close(pose_w, pose.reshape(-1, 17, 3), atol=1e-5, rtol=1e-5)
    torch.testing.assert_close(root_w, root.reshape(-1, 3), atol=1e-5, rtol=1e-5)


def test_window_form_gradients_match_full_form():
    model = random_model((3, 3))  # eval mode: batch norm uses its running statistics in both forms
    x = torch.randn(4, 9, 17, 2) * 0.1

    def grads(outputs):
        model.zero_grad()
        pose, root = outputs
        (pose.square().sum() + root.square().sum()).backward()
        return [p.grad.clone() for p in model.parameters()]

    window = grads(model.forward_window(x))
    full = grads(tuple(o[:, 0] for o in model(x)))
    for a, b in zip(window, full):
        torch.testing.assert_close(a, b, atol=1e-4, rtol=1e-4)


def test_root_is_zero_and_trajectory_starts_on_observed_ray():
    model = TemporalModel(EstimatorConfig(filter_widths=(3,), channels=8)).eval()
    model.set_normalization(np.zeros((17, 2)), np.ones((17, 2)), 4.0)
    x = torch.zeros(1, 3, 17, 2)
    x[0, 1, 0] = torch.tensor([0.1, -0.05])  # centre frame's root keypoint
    pose, root = model(x)
    assert torch.all(pose[..., 0, :] == 0)
    # A fresh trajectory head predicts no correction: the root lies on its ray at z_ref.
    torch.testing.assert_close(root[0, 0], torch.tensor([0.4, -0.2, 4.0]))


def test_bad_shapes_are_rejected():
    model = TemporalModel(EstimatorConfig(filter_widths=(3, 3), channels=8))
    with pytest.raises(ValueError, match="17, 2"):
        model(torch.zeros(1, 20, 16, 2))
    with pytest.raises(ValueError, match="9"):
        model.forward_window(torch.zeros(1, 10, 17, 2))
    with pytest.raises(ValueError, match="odd"):
        TemporalModel(EstimatorConfig(filter_widths=(2, 3)))


def test_multiply_adds_per_frame():
    model = TemporalModel(EstimatorConfig(filter_widths=(3, 3, 3), channels=256))
    c = 256
    expected = 34 * 3 * c + 2 * (c * c * 3 + c * c) + c * (16 * 3 + 3)
    assert model.macs_per_frame() == expected
    # The training form computes 9 + 3 + 1 positions of the three layers.
    assert model.macs_per_window() == 9 * 34 * 3 * c + 3 * (c * c * 4) + (c * c * 4) + c * 51


def test_dropout_mask_is_the_generator_bytes_stream_scaled():
    """The CPU dropout keeps exactly the units whose 16-bit word of ``Generator.bytes`` is at
    least p * 65536, scales them by 1 / (1 - p), and leaves the generator where ``bytes``
    would (so runs before and after the copy-free draw are the same to the bit)."""
    model = random_model((3, 3))
    model.train()
    x = torch.rand(7, 5, 13) + 0.5  # positive, odd element count: ReLU passes all of it
    model.seed_dropout(11)
    got = model._act(x)
    after = model.dropout_generator.bytes(8)
    reference = np.random.default_rng(11)
    bits = np.frombuffer(reference.bytes(2 * x.numel()), dtype=np.uint16).reshape(x.shape)
    keep = torch.from_numpy(bits >= int(round(model.dropout * 65536)))
    want = x * keep.to(x.dtype) * (1.0 / (1.0 - model.dropout))
    assert torch.equal(got, want)
    assert 0 < int(keep.sum()) < x.numel()
    assert after == reference.bytes(8)


def test_dropout_is_seeded_and_only_in_training():
    model = random_model((3, 3))
    x = torch.randn(8, 9, 17, 2) * 0.1
    model.train()
    model.seed_dropout(1)
    a, _ = model.forward_window(x)
    model.seed_dropout(1)
    b, _ = model.forward_window(x)
    model.seed_dropout(2)
    c, _ = model.forward_window(x)
    torch.testing.assert_close(a, b)
    assert (a - c).abs().max() > 1e-4
    model.eval()
    torch.testing.assert_close(model.forward_window(x)[0], model.forward_window(x)[0])
