"""Configuration of the hallucinator (torch-free, so ``posetriplet.config`` stays light).

:class:`HallucinatorConfig` is the ``hallucinate`` section of
:class:`posetriplet.config.Config`: the in-betweening model (:class:`ModelConfig`), its
training (:class:`InbetweenTrainConfig`) and the generation of new sequences
(:class:`GenerateConfig`). See ``docs/hallucinator.md``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

#: Model kinds :func:`posetriplet.hallucinator.models.build_model` knows.
MODEL_KINDS = ("delta", "rmib")


@dataclass(frozen=True)
class ModelConfig:
    """The in-betweening network."""

    kind: str = "delta"
    """``delta``: a transformer over the whole window predicting a residual over linear
    interpolation (Delta-Interpolator style, one pass per gap; the default, chosen by
    measurement, see docs/hallucinator.md); ``rmib``: the recurrent reference (Harvey et al.
    2020: state/offset/target encoders, time-to-arrival embedding, scheduled target noise,
    an LSTM run frame by frame)."""
    base: str = "hermite"
    """The interpolation the network's output is a residual over: ``lerp`` (linear, the
    Delta-Interpolator's) or ``hermite`` (cubic, starting with the context's velocity)."""
    pose_residual: float = 0.5
    """Share of the learned pose residual (each joint's residual minus the root's) applied at
    inference; training learns all of it. The root's residual is always applied in full.
    Measured on held-out demo clips, the full pose residual generalises worse than half of
    it (docs/hallucinator.md); 0 learns and applies the root trajectory only."""
    width: int = 96
    """``delta``: token width of the transformer; ``rmib``: width of the LSTM state."""
    layers: int = 2
    """``delta``: transformer encoder layers; ``rmib``: hidden layers of the decoder MLP."""
    heads: int = 4
    """``delta``: attention heads (must divide ``width``)."""
    feedforward: int = 192
    """``delta``: width of each layer's feed-forward block."""
    encoder_width: int = 64
    """``rmib``: output width of each of the state, offset and target encoders (RMIB: 256);
    their hidden layer is twice as wide."""
    dropout: float = 0.0
    """``delta``: dropout inside the transformer (0: none; the data augmentation regularises)."""
    noise_dim: int = 16
    """Noise inputs: the same key frames with different noise give different in-betweens."""
    max_gap: int = 60
    """``rmib``: a time to arrival beyond this many frames is encoded as this many (RMIB
    clamps its time-to-arrival embedding the same way)."""
    keep_bone_lengths: bool = True
    """Rebuild every predicted frame with bone lengths interpolated between the last context
    frame and the target (zero bone-length drift inside a gap)."""


@dataclass(frozen=True)
class InbetweenTrainConfig:
    """Training of the in-betweening model."""

    steps: int = 1000
    """Optimiser steps (one batch of windows each)."""
    batch_size: int = 64
    """Windows per step."""
    lr: float = 1e-3
    """Initial Adam learning rate; cosine-annealed to ``lr_final`` over ``steps``."""
    lr_final: float = 1e-4
    """Learning rate at the last step."""
    grad_clip: float = 1.0
    """Maximum gradient norm (0 disables clipping)."""
    fps: float = 30.0
    """Frame rate the training motion is resampled to; the model works at this rate."""
    context: int = 10
    """Known frames before each gap (the benchmark's protocol: 10)."""
    min_context: int = 2
    """Fewest real context frames a training window keeps; the rest repeat its first frame
    (as :func:`~posetriplet.hallucinator.inference.inbetween` pads a gap near a sequence
    start), so clips shorter than ``context + gap + 1`` still give windows."""
    short_context: float = 0.1
    """Share of windows cut to a random context of ``min_context`` to ``context`` frames."""
    gap_min: int = 1
    """Shortest gap drawn in training, frames."""
    gap_max: int = 30
    """Longest gap drawn in training, frames (``inbetween`` refuses longer gaps)."""
    mirror_probability: float = 0.5
    """Share of windows mirrored left/right (joints swapped, lateral axis negated)."""
    reverse_probability: float = 0.5
    """Share of windows played backwards (kinematically plausible motion either way; it
    doubles the variety of the little data there is)."""
    speed_range: tuple[float, float] = (0.5, 2.0)
    """Training clips are also resampled at speeds in this range (time-warp augmentation);
    ``(1, 1)`` disables it. Yaw needs no augmentation: windows are seen in the heading
    frame of their last context frame."""
    bone_weight: float = 0.5
    """Weight of the bone-length loss (predicted against true bone lengths)."""
    noise_share: float = 0.5
    """Share of every batch trained with a standard-normal noise input; the rest gets zeros,
    the deterministic in-between that ``inbetween`` and the benchmark use."""
    diversity_samples: int = 4
    """Best-of-K for the noisy share: each window draws K noise inputs, and only the one
    whose in-between comes closest to the truth is trained on (picked without gradients),
    so different noise learns different plausible motion instead of being ignored (costs K
    gradient-free forward passes on that share; 0 or 1: one plain draw)."""
    adversarial_weight: float = 0.0
    """Weight of the least-squares GAN loss of the short and long window discriminators
    (0 disables them; RMIB trains with them)."""
    discriminator_width: int = 64
    """Hidden width of each discriminator."""
    discriminator_lr: float = 1e-3
    """Adam learning rate of the discriminators."""
    short_window: int = 2
    """Frames seen by the short discriminator (RMIB: 2)."""
    long_window: int = 10
    """Frames seen by the long discriminator (RMIB: 10)."""
    target_noise: float = 0.5
    """``rmib``: standard deviation of the scheduled target noise on the offset and target
    embeddings (RMIB: 0.5), full at 30 frames or more to the target, none within 5."""
    num_threads: int = 1
    """CPU threads of torch during training (0 = torch's default); one is fastest on the
    shared 2-core machine (see :mod:`posetriplet.estimator.threads`)."""
    max_seconds: float = 0.0
    """Wall-clock budget; stops early when exceeded (0 = none; a budget makes the result
    depend on machine speed)."""
    seed: int = 0
    """Seed of the weight init, window draws, augmentation and noise."""


@dataclass(frozen=True)
class GenerateConfig:
    """Making new sequences from key frames of different clips."""

    num_sequences: int = 16
    """Sequences generated."""
    sequence_frames: int = 300
    """Frames per generated sequence (the paper: 490)."""
    key_interval: int = 30
    """Frames from one key frame to the next (the model fills ``key_interval - 1``)."""
    yaw_jitter_deg: float = 30.0
    """Each key frame's heading is the drawn heading change plus a uniform yaw in +- this, degrees."""
    offset_jitter: float = 0.05
    """Standard deviation (metres) of Gaussian noise added to each drawn horizontal root
    displacement; the displacement itself is drawn from the data (over ``key_interval``
    frames, in the heading frame)."""
    noise: float = 1.0
    """Scale of the model's noise input while generating (0: the deterministic in-between)."""
    lift_to_ground: bool = True
    """Lift every generated frame whose lowest joint is below the ground (``z = 0``) onto it
    (the imitator's humanoid cannot stand in the floor); key frames stay as they are."""
    seed: int = 0
    """Seed of the key-frame draws, yaw, offsets and noise."""


@dataclass(frozen=True)
class HallucinatorConfig:
    """The ``hallucinate`` stage and ``train-inbetween`` / ``inbetween`` commands."""

    model: ModelConfig = field(default_factory=ModelConfig)
    """The in-betweening network."""
    train: InbetweenTrainConfig = field(default_factory=InbetweenTrainConfig)
    """Its training."""
    generate: GenerateConfig = field(default_factory=GenerateConfig)
    """Generation of new sequences."""
    eval_gaps: tuple[int, ...] = (5, 15, 30)
    """Gaps (frames) the stage's ``--test`` evaluation reports."""
