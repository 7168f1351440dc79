"""DVC stage `report`: every round's figures in one table (for `dvc plots`) and a picture.

Reads each round's evaluation and imitation metrics, writes ``rounds.json`` (the table),
``rounds.csv`` (one row a round, plotted by ``dvc plots show``) and a skeleton animation
of one test clip: the last round's estimate beside the ground truth.
"""

import csv
import io
import json

from common import parser, run

from posetriplet.render import render_skeletons
from posetriplet.store import atomic_path, read_store

COLUMNS = ("round", "mpjpe", "pa_mpjpe", "n_mpjpe", "pck150", "auc", "imitation_zero_termination_share",
           "imitation_tracking_mpjpe")


def round_row(k: int, evaluation: dict, imitation: dict) -> dict:
    rollout = imitation.get("rollout", {})
    tracking = rollout.get("tracking_mpjpe")
    return {"round": k, **{c: evaluation["overall"][c] for c in COLUMNS[1:6]},
            "imitation_zero_termination_share": rollout.get("zero_termination_share"),
            "imitation_tracking_mpjpe": None if tracking is None else 1000.0 * tracking}


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--evaluations", nargs="+", required=True, help="evaluate metrics JSON, one per round")
    p.add_argument("--imitations", nargs="+", required=True, help="imitate metrics JSON, one per round")
    p.add_argument("--estimate", required=True, help="the last round's estimated test store")
    p.add_argument("--test", required=True, help="test store with ground truth")
    p.add_argument("--clip", default="walk", help="test clip to animate")
    p.add_argument("--table", required=True)
    p.add_argument("--plot", required=True)
    p.add_argument("--gif", required=True)
    args = p.parse_args()
    if len(args.evaluations) != len(args.imitations):
        raise SystemExit("error: one imitation metrics file per evaluation is needed")
    rows = [round_row(k, json.load(open(e)), json.load(open(i)))
            for k, (e, i) in enumerate(zip(args.evaluations, args.imitations))]
    with atomic_path(args.table) as tmp:
        tmp.write_text(json.dumps({"rounds": rows, "last": rows[-1]}, indent=2) + "\n")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    with atomic_path(args.plot) as tmp:
        tmp.write_text(buffer.getvalue())
    estimate, truth = read_store(args.estimate), read_store(args.test)
    render_skeletons([estimate.sequence(args.clip)["joints_3d_camera"], truth.sequence(args.clip)["joints_3d_camera"]],
                     [f"round {len(rows) - 1} estimate", "ground truth"], args.gif,
                     fps=float(truth.sequence_fps()[truth.index(args.clip)]), frame="camera")
    for row in rows:
        print(f"round {row['round']}: MPJPE {row['mpjpe']:.1f} mm, PA-MPJPE {row['pa_mpjpe']:.1f} mm")


if __name__ == "__main__":
    run(main)
