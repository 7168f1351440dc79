"""DVC stage `prepare`: demo mocap -> unlabeled 2D training store + 3D test store.

The training clips are seen from several seeded random cameras and keep only their 2D
side (pixels, confidence, intrinsics): the self-supervised input. The test clips keep
3D ground truth (world and camera frame) beside their 2D, one camera each.
"""

from common import config_from, parser, run

from posetriplet.camera import CameraSampler
from posetriplet.config import to_dict
from posetriplet.formats.demo import load_demo_mocap, split_demo
from posetriplet.store import make_provenance, write_store
from posetriplet.views import view_motion


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--train-out", required=True)
    p.add_argument("--test-out", required=True)
    args = p.parse_args()
    config = config_from(args)
    cfg = config.prepare
    motion = load_demo_mocap(cfg.mocap, fps=cfg.fps)
    train, test = split_demo(motion, cfg.test_clips)
    # Separate streams so changing the number of training views leaves the test cameras alone.
    train_2d = view_motion(train, CameraSampler(config.camera, seed=[cfg.seed, 1]), cfg.cameras_per_clip,
                           keep_3d=False)
    test_3d = view_motion(test, CameraSampler(config.camera, seed=[cfg.seed, 2]), 1, keep_3d=True)
    settings = {"prepare": to_dict(cfg), "camera": to_dict(config.camera)}
    for out, data in ((args.train_out, train_2d), (args.test_out, test_3d)):
        write_store(out, data, make_provenance("prepare", settings, {"mocap": cfg.mocap}, args.round))
        print(f"wrote {out}: {len(data)} sequences, {data.num_frames} frames")


if __name__ == "__main__":
    run(main)
