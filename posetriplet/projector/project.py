"""The ``project`` transform: world-frame 3D motion -> 2D-3D training pairs for the estimator.

Each 3D sequence is seen ``cameras_per_sequence`` times; of those views, a share
``learned_fraction`` (rounded per sequence, the remainder drawn at random) uses learned
cameras and the rest heuristic ones:

- a **heuristic** view is the whole sequence under one random camera of the foundation's
  sampler, named ``<name>/cam<k>``; a sequence that travels further than any camera of
  the sampler's distance range can see is halved until each piece can be seen, and the
  pieces are named ``<name>/cam<k>/<j>`` (counted as ``heuristic_splits``);
- a **learned** view cuts the sequence into windows of ``window`` frames and gives each
  window the camera the generator (:mod:`.learned`, trained here against the real
  unlabeled 2D) regresses for it. Every window is written as its own sequence
  ``<name>/gan<k>/<i>``, widened by ``context`` frames on both sides under the same camera,
  so that estimator training windows centred near a window's edge still see real motion
  instead of replicated frames. A generated camera that fails the validity check (finite,
  every joint ``min_depth`` in front) is replaced by a heuristic one; the count is reported;
- with ``source_view``, a sequence whose store carries the camera it was estimated from
  (``camera_intrinsics``/``camera_image_size``/``camera_rotation``/``camera_translation``, as
  ``estimate`` writes them and ``imitate`` passes them on) gets one more view through that
  camera, named ``<name>/src``; a body that drifted to within ``min_depth`` of it gets a
  heuristic camera instead (counted as ``source_fallbacks``).

Bone-length augmentation (``bone_global``, ``bone_per_bone``; see :mod:`.heuristic`)
gives every view its own body proportions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..camera import Camera, CameraSampler, CameraSamplerConfig
from ..errors import InputError
from ..estimator.data import FrameWindows, ray_slopes
from ..store import MotionSet
from ..views import camera_fields, view_with_camera
from .heuristic import augment_bone_lengths
from .config import ProjectConfig
from .learned import generate_cameras, train_camera_gan


@dataclass
class ProjectResult:
    pairs: MotionSet
    info: dict


def _learned_counts(n_seq: int, config: ProjectConfig, rng: np.random.Generator) -> np.ndarray:
    exact = config.learned_fraction * config.cameras_per_sequence
    base = int(np.floor(exact))
    return base + (rng.random(n_seq) < exact - base).astype(int)


def _heuristic_pieces(joints: np.ndarray, sampler: CameraSampler, start: int = 0) -> list[tuple[int, Camera]]:
    """``[(first frame, camera), ...]``: one camera for the whole sequence, or — when the
    motion travels too far for any camera of the sampler's range to see all of it — the
    sequence halved until every piece has one."""
    try:
        return [(start, sampler.sample(joints))]
    except ValueError:
        if len(joints) < 2:
            raise
    half = len(joints) // 2
    return _heuristic_pieces(joints[:half], sampler, start) + _heuristic_pieces(joints[half:], sampler, start + half)


def project_motion(motion: MotionSet, real_2d: MotionSet | None, config: ProjectConfig,
                   camera: CameraSamplerConfig | None = None, device=None, progress: bool = True,
                   source=None) -> ProjectResult:
    """2D-3D pairs of ``motion`` (world ``joints_3d``) under mixed cameras (module docstring).

    ``real_2d`` (``joints_2d`` + ``camera_intrinsics``) is the real unlabeled 2D the
    discriminator learns from; it is only needed when ``learned_fraction > 0``.
    """
    if "joints_3d" not in motion.frames:
        raise InputError(source, "no joints_3d (world-frame 3D motion) to project")
    if not 0.0 <= config.learned_fraction <= 1.0:
        raise InputError(source, f"learned_fraction must be in [0, 1], got {config.learned_fraction}")
    if config.cameras_per_sequence < 1:
        raise InputError(source, f"cameras_per_sequence must be at least 1, got {config.cameras_per_sequence}")
    camera = camera or CameraSamplerConfig()
    if device is None:
        from ..estimator.train import default_device

        device = default_device()
    rng = np.random.default_rng([config.seed, 11])
    sampler = CameraSampler(camera, seed=np.random.default_rng([config.seed, 12]))
    learned = _learned_counts(len(motion), config, rng) if config.learned_fraction > 0 else np.zeros(len(motion), int)
    info: dict = {"heuristic_views": 0, "heuristic_splits": 0, "learned_windows": 0, "learned_fallbacks": 0,
                  "source_views": 0, "source_fallbacks": 0, "gan_history": []}
    source_cameras = _source_cameras(motion) if config.source_view else [None] * len(motion)
    # Their own streams, so that the other views are the same with and without source views.
    source_rng = np.random.default_rng([config.seed, 15])
    source_sampler = CameraSampler(camera, seed=np.random.default_rng([config.seed, 16]))

    generator = None
    if learned.sum() > 0:
        if real_2d is None:
            raise InputError(source, "learned cameras need the real 2D input (learned_fraction > 0)")
        gan = train_camera_gan(
            FrameWindows(motion.frames["joints_3d"], motion.lengths, config.window, seed=[config.seed, 13]),
            FrameWindows(ray_slopes(real_2d, source), real_2d.lengths, config.window, seed=[config.seed, 14]),
            config.window, config.gan_steps, config.gan_batch_size, config.gan_lr, config.gan_channels,
            config.noise_dim, config.bounds, seed=config.seed, device=device, progress=progress,
            num_threads=config.gan_threads, diversity_weight=config.gan_diversity_weight)
        generator = gan.generator.cpu()
        info["gan_history"] = gan.history

    names, sources, frames, cameras, fps = [], [], [], [], []
    rates = motion.sequence_fps() if ("fps" in motion.sequences or motion.fps) else np.full(len(motion), np.nan)

    def add(name, src, joints, cam, rate):
        names.append(name)
        sources.append(src)
        frames.append({"joints_3d": joints.astype(np.float32), **view_with_camera(joints, cam)})
        cameras.append(cam)
        fps.append(rate)

    for i, seq in enumerate(motion):
        joints_all = np.asarray(seq["joints_3d"], dtype=np.float64)
        if source_cameras[i] is not None:
            joints = augment_bone_lengths(joints_all[None], source_rng, config.bone_global, config.bone_per_bone)[0]
            cam = source_cameras[i]
            if cam.world_to_camera(joints)[..., 2].min() < config.bounds.min_depth:
                cam = source_sampler.sample(joints)
                info["source_fallbacks"] += 1
            add(f"{seq['name']}/src", seq["source"], joints, cam, rates[i])
            info["source_views"] += 1
        for k in range(config.cameras_per_sequence):
            joints = augment_bone_lengths(joints_all[None], rng, config.bone_global, config.bone_per_bone)[0]
            if k >= learned[i]:
                pieces = _heuristic_pieces(joints, sampler)
                for j, (start, cam) in enumerate(pieces):
                    stop = pieces[j + 1][0] if j + 1 < len(pieces) else len(joints)
                    suffix = f"/{j}" if len(pieces) > 1 else ""
                    add(f"{seq['name']}/cam{k}{suffix}", seq["source"], joints[start:stop], cam, rates[i])
                info["heuristic_views"] += 1
                info["heuristic_splits"] += len(pieces) - 1
                continue
            t = len(joints)
            starts = np.arange(0, t, config.window)
            # The generator sees exactly `window` frames (edge-replicated at the end).
            idx = np.minimum(starts[:, None] + np.arange(config.window)[None, :], t - 1)
            rotation, translation, valid = generate_cameras(
                generator, joints[idx], seed=int(rng.integers(2**31)))
            for w, start in enumerate(starts):
                lo, hi = max(0, start - config.context), min(t, start + config.window + config.context)
                piece = joints[lo:hi]
                focal = rng.uniform(*camera.focal)
                if valid[w]:
                    cam = Camera(np.array([focal, focal, camera.image_size[0] / 2, camera.image_size[1] / 2]),
                                 np.array(camera.image_size, dtype=np.float64), rotation[w], translation[w])
                    if cam.world_to_camera(piece)[..., 2].min() < config.bounds.min_depth:
                        cam = None  # the context frames walked in front of the camera
                else:
                    cam = None
                if cam is None:
                    cam = sampler.sample(piece)
                    info["learned_fallbacks"] += 1
                add(f"{seq['name']}/gan{k}/{w}", seq["source"], piece, cam, rates[i])
                info["learned_windows"] += 1
    per_sequence = camera_fields(cameras)
    if not np.isnan(fps).any():
        per_sequence["fps"] = np.array(fps, dtype=np.float64)
    pairs = MotionSet.from_sequences(names, frames, per_sequence=per_sequence, sources=sources,
                                     fps=motion.fps, attrs={"project": {k: v for k, v in info.items()
                                                                        if k != "gan_history"}})
    return ProjectResult(pairs, info)


SOURCE_CAMERA_FIELDS = ("camera_intrinsics", "camera_image_size", "camera_rotation", "camera_translation")


def _source_cameras(motion: MotionSet) -> list[Camera | None]:
    """Per sequence, the camera it was estimated from, or ``None`` where the store has none
    (fields missing, not finite, or no focal length: motion joined from stores without cameras)."""
    if not all(k in motion.sequences for k in SOURCE_CAMERA_FIELDS):
        return [None] * len(motion)
    fields = [np.asarray(motion.sequences[k], dtype=np.float64) for k in SOURCE_CAMERA_FIELDS]
    cameras = []
    for i in range(len(motion)):
        values = [f[i] for f in fields]
        finite = all(np.isfinite(v).all() for v in values)
        cameras.append(Camera(*values) if finite and values[0][0] > 0 else None)
    return cameras


def empty_pairs() -> MotionSet:
    """A pair store with every field of :func:`project_motion`'s and no sequence."""
    J = 17
    frames = {"joints_3d": np.zeros((0, J, 3), np.float32), "joints_3d_camera": np.zeros((0, J, 3), np.float32),
              "joints_2d": np.zeros((0, J, 2), np.float32), "confidence": np.zeros((0, J), np.float32)}
    sequences = {"camera_intrinsics": np.zeros((0, 4)), "camera_image_size": np.zeros((0, 2)),
                 "camera_rotation": np.zeros((0, 3, 3)), "camera_translation": np.zeros((0, 3)),
                 "fps": np.zeros(0)}
    return MotionSet([], np.zeros(0, np.int64), frames, sequences)


def _fields(path) -> list[str]:
    from ..store import read_store_fields

    return read_store_fields(path)


def tracking_errors(motion: MotionSet) -> np.ndarray:
    """Per frame, the root-relative mean joint distance (m) between the simulated ``joints_3d``
    and the ``reference_joints_3d`` the imitator tracked ``(F,)``: the imitator's own measure
    of how far it lost its reference, which needs no ground truth."""
    from .. import metrics

    sim = metrics.root_relative(np.asarray(motion.frames["joints_3d"], dtype=np.float64))
    ref = metrics.root_relative(np.asarray(motion.frames["reference_joints_3d"], dtype=np.float64))
    return np.linalg.norm(sim - ref, axis=-1).mean(axis=-1)


def simulated_segments(motion: MotionSet, min_frames: int, margin: int,
                       max_tracking_error: float = 0.0) -> tuple[MotionSet, dict]:
    """The stretches of simulated motion the estimator may learn from.

    A fail-safe frame (``fail_safe`` = 1, written by the imitator's rollout) is a copy of the
    reference, not simulation, and the ``margin`` frames before it are the humanoid already
    losing the reference; both are cut out, and each sequence is split at the cuts into
    ``<name>/seg<i>`` pieces of at least ``min_frames`` frames. With ``max_tracking_error`` > 0
    (m), frames whose :func:`tracking_errors` exceed it are cut too (the humanoid off its
    reference without having fallen yet); motion without ``reference_joints_3d`` is not
    filtered. Motion without a ``fail_safe`` field passes unchanged. Returns the pieces and
    counts of what was cut.
    """
    if "fail_safe" not in motion.frames or not len(motion):
        return motion, {"fail_safe_frames": 0, "cut_frames": 0, "segments": len(motion)}
    filter_tracking = max_tracking_error > 0 and "reference_joints_3d" in motion.frames
    off_reference = tracking_errors(motion) > max_tracking_error if filter_tracking else None
    keep_rows, names, sources, lengths, seq_index = [], [], [], [], []
    fail_total = cut_total = off_total = 0
    offsets = motion.offsets
    for i, name in enumerate(motion.names):
        fail = np.asarray(motion.frames["fail_safe"][offsets[i]:offsets[i + 1]], dtype=bool)
        fail_total += int(fail.sum())
        bad = fail.copy()
        for t in np.flatnonzero(fail):
            bad[max(0, t - margin):t] = True
        if off_reference is not None:
            off = off_reference[offsets[i]:offsets[i + 1]] & ~bad
            off_total += int(off.sum())
            bad |= off
        good = ~bad
        # Runs of good frames: starts where good begins, stops where it ends.
        edges = np.flatnonzero(np.diff(np.concatenate([[0], good.astype(np.int8), [0]])))
        pieces = [(a, b) for a, b in zip(edges[::2], edges[1::2]) if b - a >= min_frames]
        kept = sum(b - a for a, b in pieces)
        cut_total += len(fail) - kept
        for j, (a, b) in enumerate(pieces):
            keep_rows.append(np.arange(offsets[i] + a, offsets[i] + b))
            names.append(name if len(pieces) == 1 and a == 0 and b == len(fail) else f"{name}/seg{j}")
            sources.append(motion.sources[i])
            lengths.append(b - a)
            seq_index.append(i)
    info = {"fail_safe_frames": fail_total, "cut_frames": int(cut_total), "segments": len(names)}
    if filter_tracking:
        info["off_reference_frames"] = off_total
    if not names:
        return motion.select(np.zeros(len(motion), dtype=bool)), info
    rows = np.concatenate(keep_rows)
    out = MotionSet(names, np.array(lengths), {k: v[rows] for k, v in motion.frames.items()},
                    {k: v[np.array(seq_index)] for k, v in motion.sequences.items()}, sources, motion.fps,
                    dict(motion.attrs))
    return out, info


def project_files(motion_paths, real_2d_path, out, config, *, round: int | None = None, stage: str = "project",
                  info_out=None, progress: bool = True) -> ProjectResult:
    """:func:`project_motion` from stores to a pair store (and an info JSON with the GAN log).

    ``motion_paths`` is one store or several (the round's imitated and re-imitated motion),
    each cut to :func:`simulated_segments` first. ``config`` is the whole
    :class:`posetriplet.config.Config` (``project`` and ``camera``).
    """
    import json
    from pathlib import Path

    from ..config import to_dict
    from ..store import atomic_path, make_provenance, read_store, write_store

    if isinstance(motion_paths, (str, Path)):
        motion_paths = [motion_paths]
    pieces, cut = [], {}
    keep_sequences = ("fps",) + (SOURCE_CAMERA_FIELDS if config.project.source_view else ())
    for i, path in enumerate(motion_paths):
        available = _fields(path)
        if "joints_3d" not in available:
            raise InputError(path, "no joints_3d (world-frame 3D motion) to project")
        tracked = config.project.max_tracking_error > 0 and "reference_joints_3d" in available
        motion = read_store(path, fields=["joints_3d"] + (["fail_safe"] if "fail_safe" in available else [])
                            + (["reference_joints_3d"] if tracked else []))
        motion, cut[str(path)] = simulated_segments(motion, config.project.min_segment_frames,
                                                    config.project.fail_safe_margin,
                                                    config.project.max_tracking_error)
        if len(motion_paths) > 1:
            motion.names = [f"{i}:{n}" for n in motion.names]
        motion.frames = {"joints_3d": motion.frames["joints_3d"]}
        motion.sequences = {k: v for k, v in motion.sequences.items() if k in keep_sequences}
        if config.project.source_view:
            # Motion without the camera it came from (hallucinated, procedural) joins with
            # all-zero cameras (no focal length), which get no source view.
            shapes = {"camera_intrinsics": (4,), "camera_image_size": (2,), "camera_rotation": (3, 3),
                      "camera_translation": (3,)}
            if not all(k in motion.sequences for k in SOURCE_CAMERA_FIELDS):
                for k in SOURCE_CAMERA_FIELDS:
                    motion.sequences[k] = np.zeros((len(motion),) + shapes[k])
        if len(motion):
            pieces.append(motion)
    real = read_store(real_2d_path) if real_2d_path is not None else None
    project_config = config.project.for_round(round)
    if pieces:
        result = project_motion(MotionSet.concatenate(pieces), real, project_config, config.camera,
                                progress=progress, source=motion_paths[0])
    else:
        # Nothing survived (e.g. re-imitation kept no sequence): an empty pair store, which
        # training skips, rather than a failed round.
        result = ProjectResult(empty_pairs(), {"heuristic_views": 0, "heuristic_splits": 0, "learned_windows": 0,
                                               "learned_fallbacks": 0, "gan_history": [], "empty": True})
    result.info["segments"] = cut
    settings = {"project": to_dict(project_config), "camera": to_dict(config.camera)}
    inputs = {f"motion{i}": p for i, p in enumerate(motion_paths)}
    if real_2d_path is not None:
        inputs["real_2d"] = real_2d_path
    write_store(out, result.pairs, make_provenance(stage, settings, inputs, round))
    if info_out is not None:
        with atomic_path(info_out) as tmp:
            Path(tmp).write_text(json.dumps(result.info, indent=2) + "\n")
    return result
