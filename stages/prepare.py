"""DVC stage `prepare`: demo mocap -> unlabeled 2D training store + 3D test store.

Every clip is split (``prepare.split``: in time by default), placed in a fixed studio rig
and seen by each of its cameras through a detector-like noise model
(posetriplet/formats/demo.py: ``demo_views``). The training store keeps only what a user's
detector output holds — 2D keypoints, confidences, intrinsics: the self-supervised input.
Its hidden 3D (world and camera frame, extrinsics) goes to a separate store that only
evaluation stages read. The test store keeps 3D ground truth beside its (equally noisy) 2D.
"""

from common import config_from, parser, run

from posetriplet.config import to_dict
from posetriplet.formats.demo import demo_views
from posetriplet.store import make_provenance, write_store


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--train-out", required=True, help="unlabeled 2D store (the self-supervised input)")
    p.add_argument("--hidden-out", required=True, help="the training clips' 3D (evaluation stages only)")
    p.add_argument("--test-out", required=True, help="test store: 2D input and 3D ground truth")
    args = p.parse_args()
    cfg = config_from(args).prepare
    unlabeled, hidden, test = demo_views(cfg)
    provenance = make_provenance("prepare", {"prepare": to_dict(cfg)}, {"mocap": cfg.mocap}, args.round)
    for out, data in ((args.train_out, unlabeled), (args.hidden_out, hidden), (args.test_out, test)):
        write_store(out, data, provenance)
        print(f"wrote {out}: {len(data)} sequences, {data.num_frames} frames")


if __name__ == "__main__":
    run(main)
