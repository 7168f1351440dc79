"""Checkpoints: round trip, foreign and truncated files."""

import numpy as np
import pytest
import torch

from posetriplet.errors import InputError
from posetriplet.hallucinator.checkpoint import load_checkpoint, save_checkpoint
from posetriplet.hallucinator.inference import inbetween

from .helpers import clip


def test_round_trip_keeps_weights_normalisation_and_config(tiny_model, demo_motion, tmp_path):
    model, config, _ = tiny_model
    path = save_checkpoint(tmp_path / "h.pt", model, config, 30.0, round=2, history=[{"step": 1}])
    ckpt = load_checkpoint(path, "cpu")
    assert ckpt.config == config and ckpt.fps == 30.0 and ckpt.payload["round"] == 2
    assert ckpt.payload["normalization"]["kind"] == "heading_frame_positions"
    assert np.allclose(ckpt.payload["normalization"]["pose_std"], model.pose_std.numpy())
    x = clip(demo_motion, "punch")[None]
    gen = [torch.Generator().manual_seed(1) for _ in range(2)]
    assert np.array_equal(inbetween(model, x[:, :10], x[:, 20], 9, 1.0, gen[0]),
                          inbetween(ckpt.model, x[:, :10], x[:, 20], 9, 1.0, gen[1]))


def test_foreign_truncated_and_missing_files(tiny_model, tmp_path):
    model, config, _ = tiny_model
    path = save_checkpoint(tmp_path / "h.pt", model, config, 30.0)
    truncated = tmp_path / "cut.pt"
    truncated.write_bytes(path.read_bytes()[:200])
    other = tmp_path / "other.pt"
    torch.save({"format": "posetriplet.estimator", "state_dict": {}}, other)
    text = tmp_path / "notes.pt"
    text.write_text("hello")
    for bad, problem in ((truncated, "not a readable torch checkpoint"), (text, "not a readable torch checkpoint"),
                         (other, "not a posetriplet hallucinator checkpoint"), (tmp_path / "absent.pt", "no such"),
                         (tmp_path, "is a directory")):
        with pytest.raises(InputError) as e:
            load_checkpoint(bad, "cpu")
        assert problem in str(e.value) and str(bad) in str(e.value) and "\n" not in str(e.value)


def test_weights_that_do_not_fit_the_stored_architecture(tiny_model, tmp_path):
    model, config, _ = tiny_model
    path = save_checkpoint(tmp_path / "h.pt", model, config, 30.0)
    payload = torch.load(path, weights_only=True)
    payload["config"]["hallucinate"]["model"]["width"] = 32
    torch.save(payload, path)
    with pytest.raises(InputError, match="weights do not fit"):
        load_checkpoint(path, "cpu")
