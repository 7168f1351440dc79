"""DVC stage `train`: 2D-3D pair store(s) (+ the real unlabeled 2D) -> estimator checkpoint.

Trains the temporal conv estimator (``estimator`` and ``train`` sections of the profile)
on the pairs the `project` stage wrote; with ``--unlabeled`` (2D only) also on the real 2D
through the self-supervised reprojection and bone-length terms; ``--init`` warm-starts
from an earlier checkpoint. ``--test`` (outside the pipeline: the pipeline's training
never sees the test split) logs test P1/P2 during training.
"""

from common import config_from, parser, run

from posetriplet.estimator.distributed import ranks_from_environment
from posetriplet.estimator.jobs import train_files


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--pairs", required=True, nargs="+", help="2D-3D pair store(s) from the project stage")
    p.add_argument("--out", required=True, help="checkpoint to write (.pt)")
    p.add_argument("--metrics", required=True, help="metrics JSON to write (loss curve, test errors)")
    p.add_argument("--unlabeled", help="real 2D store (keypoints, confidences, intrinsics) for the "
                                       "self-supervised terms")
    p.add_argument("--test", help="store with 2D input and camera-frame 3D ground truth (logging only)")
    p.add_argument("--init", help="checkpoint to warm-start from")
    args = p.parse_args()
    summary = train_files(args.pairs, args.out, config_from(args), test_path=args.test, init=args.init,
                          unlabeled_path=args.unlabeled, metrics_out=args.metrics, round=args.round)
    if not ranks_from_environment().is_main:
        return
    test = summary.get("test")
    tail = f"; test P1 {test['mpjpe']:.1f} mm, P2 {test['pa_mpjpe']:.1f} mm" if test else ""
    print(f"wrote {args.out}: {summary['steps']} steps in {summary['seconds']:.0f} s{tail}")


if __name__ == "__main__":
    run(main)
