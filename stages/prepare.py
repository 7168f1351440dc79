"""DVC stage `prepare`: demo mocap -> unlabeled 2D training store + 3D test store.

Every clip is split (``prepare.split``: in time by default), placed in a fixed studio rig
and seen by each of its cameras through a detector-like noise model. The training store
keeps only what a user's detector output holds — 2D keypoints, confidences, intrinsics:
the self-supervised input. Its hidden 3D (world and camera frame, extrinsics) goes to a
separate store that only evaluation stages read. The test store keeps 3D ground truth
beside its (equally noisy) 2D.
"""

import numpy as np
from common import config_from, parser, run

from posetriplet.camera import studio_rig
from posetriplet.config import to_dict
from posetriplet.errors import InputError
from posetriplet.formats.demo import load_demo_mocap, split_demo, split_demo_in_time
from posetriplet.store import MotionSet, make_provenance, write_store
from posetriplet.views import view_motion_in_rig


def with_truth(observed: MotionSet, truth: MotionSet) -> MotionSet:
    """The observed 2D with the ground truth beside it (the test split)."""
    frames = {**observed.frames, "joints_3d": truth.frames["joints_3d"],
              "joints_3d_camera": truth.frames["joints_3d_camera"]}
    return MotionSet(observed.names, observed.lengths, frames, {**observed.sequences, **truth.sequences},
                     observed.sources, observed.fps, observed.attrs)


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--train-out", required=True, help="unlabeled 2D store (the self-supervised input)")
    p.add_argument("--hidden-out", required=True, help="the training clips' 3D (evaluation stages only)")
    p.add_argument("--test-out", required=True, help="test store: 2D input and 3D ground truth")
    args = p.parse_args()
    config = config_from(args)
    cfg = config.prepare
    motion = load_demo_mocap(cfg.mocap, fps=cfg.fps)
    if cfg.split == "time":
        train, test = split_demo_in_time(motion, cfg.train_fraction)
    elif cfg.split == "clips":
        train, test = split_demo(motion, cfg.test_clips)
    else:
        raise InputError("prepare.split", f"unknown split {cfg.split!r}; known: time, clips")
    cameras = studio_rig(cfg.rig)
    # Separate streams, so the test views do not change when the training side does.
    train_2d, train_truth = view_motion_in_rig(train, cameras, np.random.default_rng([cfg.seed, 1]),
                                               max_offset=cfg.placement_offset, detector=cfg.detector)
    test_2d, test_truth = view_motion_in_rig(test, cameras, np.random.default_rng([cfg.seed, 2]),
                                             max_offset=cfg.placement_offset, detector=cfg.detector)
    settings = {"prepare": to_dict(cfg)}
    outputs = ((args.train_out, train_2d), (args.hidden_out, train_truth), (args.test_out, with_truth(test_2d, test_truth)))
    for out, data in outputs:
        write_store(out, data, make_provenance("prepare", settings, {"mocap": cfg.mocap}, args.round))
        print(f"wrote {out}: {len(data)} sequences, {data.num_frames} frames")


if __name__ == "__main__":
    run(main)
