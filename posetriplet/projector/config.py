"""Configuration of the ``project`` stage (torch-free, so ``posetriplet.config`` stays light)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field


@dataclass(frozen=True)
class CameraBounds:
    """Ranges the generator's cameras stay within (wider than the heuristic sampler's)."""

    distance: tuple[float, float] = (2.5, 9.0)
    """Horizontal distance beyond the motion's reach, metres (the lower end is raised to
    the farthest joint's horizontal distance from the window centre plus ``min_depth``)."""
    height: tuple[float, float] = (0.3, 3.0)
    """Camera height above the ground, metres."""
    target_height: tuple[float, float] = (0.5, 1.3)
    """Height of the point the camera looks at, metres."""
    pitch_deg: float = 15.0
    """Largest extra pitch of the optical axis, degrees."""
    roll_deg: float = 8.0
    """Largest roll about the optical axis, degrees."""
    min_depth: float = 1.0
    """Every joint must be at least this far in front of the camera, metres."""


@dataclass(frozen=True)
class ProjectConfig:
    """The ``project`` stage: 3D motion -> 2D-3D pairs under heuristic and learned cameras."""

    cameras_per_sequence: int = 4
    """Views of every 3D sequence."""
    round0_cameras_per_sequence: int = 0
    """Views of every sequence in round 0 (the procedural motion, several times the frames of a
    later round's estimates); 0: ``cameras_per_sequence``."""
    learned_fraction: float = 0.5
    """Share of the views that use learned (GAN) cameras; 0 = heuristic only (no GAN trained)."""
    round0_learned_fraction: float | None = None
    """That share in round 0 (the procedural motion); ``None``: ``learned_fraction``."""
    source_view: bool = False
    """One more view of every sequence that was estimated from a 2D video: the camera the estimate
    came from (the real 2D's intrinsics and the extrinsics ``estimate`` recovered from the motion,
    never ground truth), so that one view sees the motion as the user's own camera did. Sequences
    without such a camera (procedural or hallucinated motion) get none."""
    window: int = 64
    """Frames per learned-camera window (the generator sees one window, regresses one camera)."""
    context: int = 13
    """Frames of context written on each side of a learned window, under the same camera."""
    gan_steps: int = 400
    """Training steps of the camera generator and discriminator."""
    gan_batch_size: int = 64
    """Windows per GAN step."""
    gan_lr: float = 1e-4
    """Adam learning rate of both GAN networks."""
    gan_channels: int = 128
    """Hidden width of the generator and the discriminator."""
    gan_diversity_weight: float = 0.0
    """Weight of the camera GAN's mode-seeking term (``projector.learned.train_camera_gan``): 0
    off. Without it each seed's generator puts every window's camera at nearly one height, pitch
    and distance (docs/coevolution.md, "Why the learned cameras are a lottery")."""
    gan_threads: int = 1
    """CPU threads of torch while the GAN trains (0 = torch's default). Its nets are small:
    measured under load on 2 shared cores, a 100-step run took 3.5 s on 1 thread, 37 s on 2."""
    noise_dim: int = 16
    """Noise inputs of the generator (different cameras for the same motion)."""
    bounds: CameraBounds = field(default_factory=CameraBounds)
    """Ranges the learned cameras stay within."""
    bone_global: float = 0.0
    """Bone-length augmentation: whole-body scale drawn from ``1 +- bone_global`` (0 = off)."""
    bone_per_bone: float = 0.0
    """Bone-length augmentation: extra per-bone scale from ``1 +- bone_per_bone`` (0 = off)."""
    min_segment_frames: int = 10
    """Simulated stretches shorter than this (after cutting fail-safe frames) are dropped."""
    fail_safe_margin: int = 5
    """Frames before a fail-safe reset that are cut with it (the humanoid already losing the reference)."""
    max_tracking_error: float = 0.0
    """Simulated frames further than this (m, root-relative mean joint distance) from the
    reference the imitator tracked are cut like fail-safe frames (0 = off)."""
    seed: int = 0
    """Seed of cameras, GAN training and augmentation."""

    def for_round(self, round: int | None) -> "ProjectConfig":
        """The settings a round projects with (``round0_cameras_per_sequence`` and
        ``round0_learned_fraction`` in round 0, where set)."""
        if round != 0:
            return self
        config = self
        if self.round0_cameras_per_sequence > 0:
            config = dataclasses.replace(config, cameras_per_sequence=self.round0_cameras_per_sequence)
        if self.round0_learned_fraction is not None:
            config = dataclasses.replace(config, learned_fraction=self.round0_learned_fraction)
        return config
