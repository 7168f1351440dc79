"""DVC stage `evaluate`: a round's estimator on the test split -> 3D store + accuracy metrics.

Writes the estimated test store (camera and world frame) and a metrics JSON with P1, P2,
N-MPJPE, PCK@150 mm and AUC per sequence and overall (``posetriplet.evaluation``).
"""

import json

from common import config_from, parser, run

from posetriplet.estimator.jobs import estimate_files
from posetriplet.evaluation import evaluate_motion
from posetriplet.store import atomic_path, read_store


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--model", required=True, help="estimator checkpoint of the round")
    p.add_argument("--test", required=True, help="test store: 2D input and camera-frame 3D ground truth")
    p.add_argument("--out", required=True, help="estimated test store to write")
    p.add_argument("--metrics", required=True, help="metrics JSON to write")
    args = p.parse_args()
    estimated = estimate_files(args.model, args.test, args.out, config_from(args), round=args.round,
                               stage="evaluate")
    result = {"round": args.round, "model": args.model, **evaluate_motion(estimated, read_store(args.test),
                                                                         args.out, args.test)}
    with atomic_path(args.metrics) as tmp:
        tmp.write_text(json.dumps(result, indent=2) + "\n")
    overall = result["overall"]
    print(f"round {args.round}: MPJPE {overall['mpjpe']:.1f} mm, PA-MPJPE {overall['pa_mpjpe']:.1f} mm "
          f"on {overall['sequences']} test sequences")


if __name__ == "__main__":
    run(main)
