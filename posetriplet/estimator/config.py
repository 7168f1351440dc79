"""Configuration sections of the estimator (torch-free, so ``posetriplet.config`` stays light).

:class:`EstimatorConfig` (architecture, test-time flip, world-frame recovery) is the
``estimator`` section of :class:`posetriplet.config.Config`, :class:`TrainConfig` the
``train`` section.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field


@dataclass(frozen=True)
class WorldConfig:
    """How ``estimate`` turns camera-frame joints into world-frame motion (see :mod:`.world`)."""

    ankle_height: float | None = None
    """Height of the ankle joint above the ground in a planted foot, metres; ``None``: the
    humanoid's (``imitator.humanoid.ankle_height``, 0.055 for the demo subject)."""
    ground_quantile: float = 0.1
    """Quantile of the per-frame lowest ankle height taken as the contact height (robust to jumps)."""
    contact_band: float = 0.05
    """Frames whose lowest ankle is within this of the contact height count as ground contacts, metres."""
    min_contact_spread: float = 0.12
    """Standard deviation (metres) the contacts need along a direction before it is taken as horizontal."""
    max_plane_tilt_deg: float = 30.0
    """A contact spread direction is ignored when it tilts more than this out of the guessed horizontal."""
    refine_rounds: int = 3
    """Rounds of (pick contacts along the current up -> refit up) in the contact refinement."""
    initial_up: str = "camera"
    """First guess of up before the contact refinement: ``camera`` (level camera) or ``torso``."""
    max_torso_tilt_deg: float = 60.0
    """Mean torso direction further than this from the camera's up -> use the camera's up instead."""
    use_extrinsics: bool = True
    """Use the input's camera extrinsics when it has them (any rotation other than identity
    or a nonzero translation: identity + zero is what importers store for "unknown");
    ``False`` always recovers up and ground from the motion."""
    reset_bone_lengths: bool = True
    """Rebuild every frame with the body's bone lengths (when the stage provides them)."""
    body: str = "humanoid"
    """Whose bone lengths the world motion is rebuilt with: ``humanoid`` (``imitator.humanoid``'s)
    or ``estimated`` (the mean over every frame of the estimates themselves, left/right
    symmetric: the subject's proportions as the estimator sees them in the 2D). Either way the
    store records them (``attrs["body"]``), and ``imitate`` builds its humanoid with them."""

    def __post_init__(self):
        if self.body not in ("humanoid", "estimated"):
            from ..errors import InputError

            raise InputError("estimator.world.body", f"unknown body {self.body!r}: expected humanoid or estimated")


@dataclass(frozen=True)
class EstimatorConfig:
    """Architecture of the temporal conv estimator and its test-time behaviour."""

    filter_widths: tuple[int, ...] = (3, 3, 3)
    """Temporal filter widths (odd); the receptive field is their product (27; 81 = 3^4; 243 = 3^5)."""
    channels: int = 256
    """Width of every hidden layer (1024 in the paper; 256 keeps a 2-core CPU busy but not starved)."""
    dropout: float = 0.25
    """Dropout probability after every hidden layer (VideoPose3D: 0.25)."""
    test_flip: bool = True
    """Average the prediction with that of the left/right-mirrored input at inference."""
    num_threads: int = 1
    """CPU threads of torch at inference (0 = torch's default); see :mod:`.threads`."""
    smoothing: float = 1.0
    """Standard deviation (frames) of a Gaussian temporal filter on every estimate (0 = none).
    Measured on round-2 estimates of the unlabeled 2D: P1 / P2 109.2 / 76.9 mm unfiltered,
    108.9 / 76.9 with 1 frame, 109.9 / 78.4 with 2; jitter 2,947 -> 415 m/s^3 (clean mocap:
    a few hundred), so the imitator gets a reference it can follow."""
    min_confidence: float = 0.0
    """At inference, a 2D joint whose detector confidence is below this counts as missing: it
    is replaced by linear interpolation over time from the same joint's frames at or above it
    (nearest such frame at the ends; a joint below it in every frame is left as it is). 0: off.
    Training inputs are not repaired (the reprojection term weights each joint by its
    confidence instead). docs/estimator.md, "Low-confidence joints at inference"."""
    chunk_frames: int = 8192
    """Inference runs long sequences in chunks of this many output frames (bounds memory)."""
    world: WorldConfig = field(default_factory=WorldConfig)
    """How camera-frame estimates become world-frame motion (``estimate`` stage)."""

    @property
    def receptive_field(self) -> int:
        return math.prod(self.filter_widths)


@dataclass(frozen=True)
class TrainConfig:
    """Optimisation of the estimator (``train`` stage and ``train-supervised``)."""

    steps: int = 4000
    """Optimiser steps (one batch of windows each)."""
    batch_size: int = 512
    """Windows per step."""
    lr: float = 1e-3
    """Initial Adam learning rate."""
    lr_decay: float = 0.95
    """Multiplicative learning-rate decay per ``decay_every`` steps (VideoPose3D: 0.95 per epoch)."""
    decay_every: int = 200
    """Steps per learning-rate decay period."""
    grad_clip: float = 1.0
    """Maximum gradient norm (0 disables clipping)."""
    flip_probability: float = 0.5
    """Probability that a training window is left/right mirrored (0 disables flip augmentation)."""
    input_jitter: float | str = 0.0
    """Gaussian jitter on the labeled windows' 2D, as a fraction of the person's 2D height
    (:mod:`.augment`); ``"fit"``: sized from the real 2D, so that the labeled 2D is as rough
    as it (no jitter when a run has no real 2D)."""
    input_outlier_rate: float = 0.0
    """Chance per joint and frame that a labeled window's joint is displaced (an outlier)."""
    input_outlier_size: tuple[float, float] = (0.08, 0.3)
    """Range of an outlier's displacement, fraction of the person's 2D height."""
    pose_loss: str = "mpjpe"
    """Root-relative pose loss: ``mpjpe`` (VideoPose3D's; the default) or ``mse`` (squared
    error). Measured on the demo oracle after 600 steps (one seed each): P1/P2 95/79 mm
    with ``mpjpe``, 104/84 mm with ``mse``."""
    trajectory_weight: float = 1.0
    """Weight of the inverse-depth-weighted trajectory loss against the pose loss."""
    unlabeled_batch_size: int = 0
    """Windows of the real unlabeled 2D per step for the self-supervised terms (0 = none;
    the ``train`` stage's ``--unlabeled`` store)."""
    reprojection_weight: float = 1.0
    """Weight of the reprojection term on the unlabeled 2D (metres at the subject,
    confidence-weighted; :func:`posetriplet.estimator.train.reprojection_loss`)."""
    bone_length_weight: float = 1.0
    """Weight of the bone-length term on the unlabeled 2D's predictions (metres, against the
    mean bone lengths of the labeled batch)."""
    novel_view_weight: float = 0.0
    """Weight of the novel-view realism term (:mod:`posetriplet.estimator.novel_view`): the
    prediction for real 2D, turned about the vertical, must project to a 2D pose that a
    discriminator of real 2D poses accepts (0 = off)."""
    novel_view_lr: float = 1e-4
    """Adam learning rate of that discriminator."""
    balance_stores: bool = False
    """``train`` stage with several pair stores: draw windows from every group of stores
    (``balance_by``) equally often, however many frames it has, instead of uniformly over all
    frames."""
    balance_by: str = "store"
    """What ``balance_stores`` counts the same: every ``store``, or every ``round`` (the stores
    whose provenance names the same round — a round's imitated and hallucinated pairs — form
    one group, uniform over its frames; a store without a round is a group of its own)."""
    cameras_per_sequence: int = 0
    """``train`` stage only: with > 0 and world ``joints_3d`` in the input store, draw a fresh
    heuristic camera per window instead of the store's fixed cameras (0 = the store's pairs;
    ``balance_stores`` applies either way). Measured in the loop (docs/coevolution.md): round 0
    96.2 mm test P1 against 97.0 with the stores' views, round 1 90.3 against 84.8 (no learned
    cameras), so it is off by default."""
    warm_start_averaging: float = 0.0
    """A warm-started run (a round k >= 1 continuing P(k-1)) returns an exponential moving
    average of its weights and batch-norm statistics instead of its last iterate
    (``torch.optim.swa_utils.AveragedModel``, updated after every step); this is its horizon as
    a fraction of ``steps``, decay ``1 - 1 / (fraction * steps)`` (0 = off; 0.25 of 2,000 steps:
    decay 0.998). A run from scratch (round 0, the oracle) never averages: measured on round 0
    it was 13.4-13.6 mm P1 worse on validation (docs/estimator.md)."""
    warm_start_steps_factor: float = 1.0
    """A warm-started run trains ``round(factor * steps)`` steps (the learning-rate decay, the
    batch-norm momentum and ``warm_start_averaging``'s horizon follow that count); a run from
    scratch trains ``steps``. Rounds k >= 1 learn from every round's pairs so far, more stores
    than round 0 has; measured by retraining round 2 of a demo run (docs/estimator.md)."""
    eval_every: int = 500
    """Steps between evaluations on the test split, when one is given (0 = only at the end)."""
    max_seconds: float = 0.0
    """Wall-clock budget; stops early when exceeded (0 = none). A budget makes the result
    depend on machine speed, so deterministic runs leave it at 0."""
    num_threads: int = 1
    """CPU threads of torch during training (0 = torch's default, one per core). The results
    depend on it in the last bits (and so, through training, in the figures); a run is
    deterministic for a given count. Two are faster on an idle machine (the default profile
    sets 2: ``train_r0`` 4.2 against 6.2 min), one beside other busy processes (there two ran
    the width-256 model 14x slower, 6,100 vs 420 frames/s; :mod:`posetriplet.estimator.threads`)."""
    seed: int = 0
    """Seed of the weight init, window draws, cameras, flips, input noise and dropout."""

    def warm_started(self) -> "TrainConfig":
        """This config as a warm-started run trains it: ``warm_start_steps_factor`` x ``steps``."""
        steps = max(1, round(self.warm_start_steps_factor * self.steps))
        return self if steps == self.steps else dataclasses.replace(self, steps=steps)

    @property
    def warm_start_averaging_decay(self) -> float:
        """The moving average's decay per step in a warm-started run (0 when it is off)."""
        if self.warm_start_averaging <= 0:
            return 0.0
        return max(0.0, 1.0 - 1.0 / (self.warm_start_averaging * max(1, self.steps)))

    def __post_init__(self):
        from ..errors import InputError

        jitter = self.input_jitter
        if isinstance(jitter, bool) or not (jitter == "fit" or (isinstance(jitter, (int, float)) and jitter >= 0)):
            raise InputError("train.input_jitter", f"must be a number >= 0 or 'fit', got {jitter!r}")
        if self.balance_by not in ("store", "round"):
            raise InputError("train.balance_by", f"must be 'store' or 'round', got {self.balance_by!r}")
        if not 0 <= self.warm_start_averaging <= 1:
            raise InputError("train.warm_start_averaging", f"must be a fraction of the steps in [0, 1], got "
                                                           f"{self.warm_start_averaging!r}")
        if not (isinstance(self.warm_start_steps_factor, (int, float)) and self.warm_start_steps_factor > 0):
            raise InputError("train.warm_start_steps_factor", f"must be a number > 0, got "
                                                              f"{self.warm_start_steps_factor!r}")
        if not 0 <= self.input_outlier_rate <= 1:
            raise InputError("train.input_outlier_rate", f"must be in [0, 1], got {self.input_outlier_rate!r}")
        lo, hi = self.input_outlier_size
        if not 0 <= lo <= hi:
            raise InputError("train.input_outlier_size", f"must be (low, high) with 0 <= low <= high, got "
                                                         f"{self.input_outlier_size!r}")
