"""The embedded demo mocap (``data/deepmimic_h36m17.npz``, see ``data/README.md``).

Twenty DeepMimic clips converted to H36M-17 world joints (metres, Z up) at 16-60 fps.
:func:`load_demo_mocap` resamples every clip to one rate. Two splits:
:func:`split_demo_in_time` (the pipeline's: the first 70% of every clip is unlabeled
training 2D, the rest is the test split) and :func:`split_demo` (whole clips held out,
:data:`DEMO_TEST_CLIPS`: walk, run, jump, kick, punch and one turn; what the benchmarks use
to score on motion never trained on).
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np

from .. import skeleton
from ..errors import InputError
from ..motion import resample
from ..store import MotionSet

DEMO_PATH = Path(__file__).resolve().parents[2] / "data" / "deepmimic_h36m17.npz"
DEMO_TEST_CLIPS: tuple[str, ...] = ("walk", "run", "jump", "kick", "punch", "walker_turn_left0")


def load_demo_mocap(path: str | Path = DEMO_PATH, fps: float | None = 30.0) -> MotionSet:
    """Read the demo mocap as a :class:`MotionSet` of ``joints_3d`` (world, metres, Z up).

    Every clip is resampled to ``fps`` (``None`` keeps each clip's own rate); the
    per-sequence ``fps`` field records the rate.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(path, "no such file")
    try:
        data = np.load(path, allow_pickle=False)
        keys = set(data.files)
    except (zipfile.BadZipFile, ValueError, OSError) as e:
        raise InputError(path, f"not an npz file ({type(e).__name__})")
    missing = {"clip_names", "fps"} - keys
    if missing:
        raise InputError(path, f"not a demo mocap file: missing key(s) {', '.join(sorted(missing))}")
    names = [str(n) for n in data["clip_names"]]
    rates = np.asarray(data["fps"], dtype=np.float64)
    if len(rates) != len(names):
        raise InputError(path, f"{len(rates)} fps values for {len(names)} clips")
    clips, out_fps = [], []
    for name, rate in zip(names, rates):
        if name not in keys:
            raise InputError(path, f"clip {name!r} is listed in clip_names but missing")
        joints = np.asarray(data[name], dtype=np.float32)
        if joints.ndim != 3 or joints.shape[1:] != (skeleton.NUM_JOINTS, 3):
            raise InputError(path, f"clip {name!r} has shape {joints.shape}, expected (T, 17, 3)")
        if not np.isfinite(joints).all():
            raise InputError(path, f"clip {name!r} holds NaN or inf values")
        target = rate if fps is None else fps
        clips.append({"joints_3d": resample(joints, rate, target)})
        out_fps.append(target)
    return MotionSet.from_sequences(
        names, clips, per_sequence={"fps": np.array(out_fps)},
        fps=fps, attrs={"source_file": path.name})


def split_demo_in_time(motion: MotionSet, train_fraction: float = 0.7) -> tuple[MotionSet, MotionSet]:
    """``(train, test)``: the first ``train_fraction`` of every clip, and the rest.

    Both sides hold every kind of motion and no frame is in both, as in the paper's protocol
    (training and test subjects perform the same actions). Each piece keeps its clip's name
    and source; frame arrays are cut, per-sequence arrays kept.
    """
    if not 0.0 < train_fraction < 1.0:
        raise InputError(None, f"train_fraction must be strictly between 0 and 1, got {train_fraction}")
    cut = np.maximum(1, np.minimum(motion.lengths - 1, np.round(motion.lengths * train_fraction).astype(np.int64)))
    if (motion.lengths < 2).any():
        short = [n for n, L in zip(motion.names, motion.lengths) if L < 2]
        raise InputError(None, f"clip(s) too short to split in time: {', '.join(short)}")
    offsets = motion.offsets

    def piece(first: bool) -> MotionSet:
        rows = np.concatenate([np.arange(o, o + c) if first else np.arange(o + c, e)
                               for o, c, e in zip(offsets[:-1], cut, offsets[1:])])
        lengths = cut if first else motion.lengths - cut
        return MotionSet(list(motion.names), lengths, {k: v[rows] for k, v in motion.frames.items()},
                         {k: v.copy() for k, v in motion.sequences.items()}, list(motion.sources), motion.fps,
                         dict(motion.attrs))

    return piece(True), piece(False)


def split_demo(motion: MotionSet, test_clips=DEMO_TEST_CLIPS) -> tuple[MotionSet, MotionSet]:
    """``(train, test)`` by source clip name; unknown test clip names are an error."""
    unknown = set(test_clips) - set(motion.sources)
    if unknown:
        raise InputError(None, f"test clip(s) not in the mocap: {', '.join(sorted(unknown))}")
    is_test = np.array([s in set(test_clips) for s in motion.sources])
    return motion.select(~is_test), motion.select(is_test)


def demo_views(config) -> tuple[MotionSet, MotionSet, MotionSet]:
    """The demo data set as the pipeline sees it, from a :class:`posetriplet.config.PrepareConfig`:
    ``(unlabeled, hidden, test)``.

    Every clip is split (``config.split``), placed in the studio rig (``config.rig``) and
    seen by each of its cameras through the detector noise model (``config.detector``).
    ``unlabeled`` holds what a detector's output holds (2D keypoints, confidences,
    intrinsics); ``hidden`` the same sequences' 3D and extrinsics (evaluation only); ``test``
    the test pieces' noisy 2D beside their 3D ground truth.
    """
    from ..camera import studio_rig
    from ..views import view_motion_in_rig

    motion = load_demo_mocap(config.mocap, fps=config.fps)
    if config.split == "time":
        train, test = split_demo_in_time(motion, config.train_fraction)
    elif config.split == "clips":
        train, test = split_demo(motion, config.test_clips)
    else:
        raise InputError("prepare.split", f"unknown split {config.split!r}; known: time, clips")
    cameras = studio_rig(config.rig)
    # Separate streams, so the test views do not change when the training side does.
    unlabeled, hidden = view_motion_in_rig(train, cameras, np.random.default_rng([config.seed, 1]),
                                           max_offset=config.placement_offset, detector=config.detector)
    test_2d, test_truth = view_motion_in_rig(test, cameras, np.random.default_rng([config.seed, 2]),
                                             max_offset=config.placement_offset, detector=config.detector)
    frames = {**test_2d.frames, "joints_3d": test_truth.frames["joints_3d"],
              "joints_3d_camera": test_truth.frames["joints_3d_camera"]}
    test = MotionSet(test_2d.names, test_2d.lengths, frames, {**test_2d.sequences, **test_truth.sequences},
                     test_2d.sources, test_2d.fps, test_2d.attrs)
    return unlabeled, hidden, test
