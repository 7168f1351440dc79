"""DVC stage `oracle`: the same estimator trained on the unlabeled clips' real 3D -> test accuracy.

Evaluation only: the supervised upper bound the loop is measured against (the paper's
"oracle", 37.2 mm on Human3.6M). It trains on the hidden 3D of the training clips with a
fresh heuristic camera per window (`posetriplet train-supervised`), at the profile's
estimator size, step budget and input noise (its jitter sized on the same real 2D as every
round's), and is scored on the test split like every round.
Nothing in the loop reads its outputs.
"""

import json

from common import config_from, parser, run

from posetriplet.estimator.distributed import ranks_from_environment
from posetriplet.estimator.jobs import estimate_files, train_supervised_files
from posetriplet.evaluation import evaluate_motion
from posetriplet.store import atomic_path, read_store


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--hidden", required=True, help="the training clips' hidden 3D (world joints_3d)")
    p.add_argument("--real-2d", help="the unlabeled 2D (2D only): sizes train.input_jitter 'fit' as for every round")
    p.add_argument("--test", required=True, help="test store: 2D input and camera-frame 3D ground truth")
    p.add_argument("--model-out", required=True, help="oracle checkpoint to write")
    p.add_argument("--estimate-out", required=True, help="the oracle's test estimates (store)")
    p.add_argument("--metrics", required=True, help="metrics JSON to write")
    args = p.parse_args()
    config = config_from(args)
    train_supervised_files(args.hidden, args.model_out, config, real_2d_path=args.real_2d)
    if not ranks_from_environment().is_main:
        return  # under torchrun, rank 0 estimates and scores
    estimated = estimate_files(args.model_out, args.test, args.estimate_out, config, stage="oracle")
    result = {"model": args.model_out, **evaluate_motion(estimated, read_store(args.test), args.estimate_out, args.test)}
    with atomic_path(args.metrics) as tmp:
        tmp.write_text(json.dumps(result, indent=2) + "\n")
    print(f"oracle: MPJPE {result['overall']['mpjpe']:.1f} mm, PA-MPJPE {result['overall']['pa_mpjpe']:.1f} mm")


if __name__ == "__main__":
    run(main)
