"""The embedded demo mocap (``data/deepmimic_h36m17.npz``, see ``data/README.md``).

Twenty DeepMimic clips converted to H36M-17 world joints (metres, Z up) at 16-60 fps.
:func:`load_demo_mocap` resamples every clip to one rate; :data:`DEMO_TEST_CLIPS` is the
documented held-out split (walk, run, jump, kick, punch and one turn); every other clip
is unlabeled training 2D.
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


def split_demo(motion: MotionSet, test_clips=DEMO_TEST_CLIPS) -> tuple[MotionSet, MotionSet]:
    """``(train, test)`` by source clip name; unknown test clip names are an error."""
    unknown = set(test_clips) - set(motion.sources)
    if unknown:
        raise InputError(None, f"test clip(s) not in the mocap: {', '.join(sorted(unknown))}")
    is_test = np.array([s in set(test_clips) for s in motion.sources])
    return motion.select(~is_test), motion.select(is_test)
