"""DVC stage `report`: every round's figures in one table (for `dvc plots`) and pictures.

Reads each round's test evaluation and diagnosis (and the oracle's evaluation) and writes
``rounds.json`` (the table: one row a round, the oracle and the gap to it), ``rounds.csv``
(plotted by ``dvc plots show``), ``rounds.png`` (test error and the error of each round's
generated data, by round) and a skeleton animation of one test clip: the last round's
estimate beside the ground truth.
"""

import csv
import io
import json

from common import parser, run

from posetriplet.render import render_skeletons
from posetriplet.store import atomic_path, read_store

COLUMNS = ("round", "mpjpe", "pa_mpjpe", "pck150", "auc", "estimated_mpjpe", "estimated_pa_mpjpe",
           "estimated_root_error", "clean_motion_falls", "imitated_mpjpe", "imitated_pa_mpjpe", "imitation_zero_termination_share", "imitation_falls_per_minute",
           "imitation_residual_force_bw", "imitation_foot_skating", "imitation_jitter_ratio",
           "hallucinated_kept", "reimitation_foot_skating_before", "reimitation_foot_skating_after",
           "reimitation_bone_drift_mm_before", "reimitation_bone_drift_mm_after", "hallucinator_gap15_mm", "hallucinator_gap15_pose_mm", "hallucinator_gap15_root_mm",
           "hallucinator_gap30_mm", "lerp_gap15_mm", "lerp_gap30_mm")


def round_row(k: int, evaluation: dict, diagnosis: dict) -> dict:
    overall = evaluation["overall"]
    imitation = diagnosis.get("imitation", {})
    row = {"round": k, **{c: overall[c] for c in ("mpjpe", "pa_mpjpe", "pck150", "auc")},
           "estimated_mpjpe": diagnosis.get("estimated", {}).get("mpjpe"),
           "estimated_pa_mpjpe": diagnosis.get("estimated", {}).get("pa_mpjpe"),
           "estimated_root_error": diagnosis.get("estimated", {}).get("root_error"),
           "clean_motion_falls": imitation.get("clean_motion_falls", {}).get("falls"),
           "imitated_mpjpe": diagnosis.get("imitated", {}).get("mpjpe"),
           "imitated_pa_mpjpe": diagnosis.get("imitated", {}).get("pa_mpjpe"),
           "imitation_zero_termination_share": imitation.get("zero_termination_share"),
           "imitation_falls_per_minute": imitation.get("falls_per_minute"),
           "imitation_residual_force_bw": imitation.get("residual_force_body_weights"),
           "imitation_foot_skating": imitation.get("foot_skating"),
           "imitation_jitter_ratio": imitation.get("jitter_ratio"),
           "hallucinated_kept": diagnosis.get("reimitation", {}).get("kept_sequences")}
    kept = diagnosis.get("reimitation", {}).get("kept", {})
    for key in ("foot_skating", "bone_drift_mm"):
        for side in ("before", "after"):
            row[f"reimitation_{key}_{side}"] = kept.get(f"{key}_{side}")
    inbetweening = diagnosis.get("hallucination", {}).get("inbetweening_on_hidden_3d", {})
    for gap in ("15", "30"):
        model = inbetweening.get(gap, {}).get("model", {})
        row[f"hallucinator_gap{gap}_mm"] = model.get("mpjpe")
        row[f"lerp_gap{gap}_mm"] = inbetweening.get(gap, {}).get("lerp", {}).get("mpjpe")
    model15 = inbetweening.get("15", {}).get("model", {})
    row["hallucinator_gap15_pose_mm"], row["hallucinator_gap15_root_mm"] = model15.get("pose"), model15.get("root")
    return row


def plot_rounds(rows: list[dict], oracle: dict | None, out) -> None:
    import matplotlib

    matplotlib.use("Agg")
    from matplotlib.figure import Figure

    fig = Figure(figsize=(7, 4))
    ax = fig.add_subplot(1, 1, 1)
    rounds = [r["round"] for r in rows]
    ax.plot(rounds, [r["mpjpe"] for r in rows], "o-", label="test P1")
    ax.plot(rounds, [r["pa_mpjpe"] for r in rows], "s-", label="test P2")
    est = [(r["round"], r["estimated_pa_mpjpe"]) for r in rows if r["estimated_pa_mpjpe"] is not None]
    if est:
        ax.plot(*zip(*est), "^--", label="estimates of the unlabeled 2D, P2")
    imi = [(r["round"], r["imitated_pa_mpjpe"]) for r in rows if r["imitated_pa_mpjpe"] is not None]
    if imi:
        ax.plot(*zip(*imi), "v--", label="imitated motion, P2")
    if oracle is not None:
        ax.axhline(oracle["mpjpe"], color="k", ls=":", label=f"oracle P1 ({oracle['mpjpe']:.0f} mm)")
    ax.set_xlabel("round")
    ax.set_ylabel("mm")
    ax.set_xticks(rounds)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="upper right")
    ax.set_title("Co-evolution: error by round")
    fig.tight_layout()
    with atomic_path(out) as tmp:
        fig.savefig(tmp, format="png", dpi=100)


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--evaluations", nargs="+", required=True, help="evaluate metrics JSON, one per round")
    p.add_argument("--diagnoses", nargs="+", required=True, help="diagnose JSON, one per round")
    p.add_argument("--oracle", help="the oracle's evaluation JSON")
    p.add_argument("--ablation", help="evaluation JSON of a round trained without its hallucinated pairs")
    p.add_argument("--ablation-round", type=int, help="the round of --ablation")
    p.add_argument("--estimate", required=True, help="the last round's estimated test store")
    p.add_argument("--test", required=True, help="test store with ground truth")
    p.add_argument("--clip", default="walk", help="test clip (source name) to animate")
    p.add_argument("--table", required=True)
    p.add_argument("--plot", required=True)
    p.add_argument("--figure", required=True, help="per-round plot (PNG)")
    p.add_argument("--gif", required=True)
    args = p.parse_args()
    if len(args.evaluations) != len(args.diagnoses):
        raise SystemExit("error: one diagnosis per evaluation is needed")
    rows = [round_row(k, json.load(open(e)), json.load(open(d)))
            for k, (e, d) in enumerate(zip(args.evaluations, args.diagnoses))]
    table = {"rounds": rows, "last": rows[-1]}
    oracle = None
    if args.oracle:
        oracle = json.load(open(args.oracle))["overall"]
        table["oracle"] = {k: oracle[k] for k in ("mpjpe", "pa_mpjpe", "pck150", "auc")}
        table["last_over_oracle"] = rows[-1]["mpjpe"] / oracle["mpjpe"]
    if args.ablation:
        without = json.load(open(args.ablation))["overall"]
        k = args.ablation_round
        table["ablation"] = {"round": k, "without_hallucination": {c: without[c] for c in ("mpjpe", "pa_mpjpe",
                                                                                          "pck150", "auc")},
                             "with_hallucination": {c: rows[k][c] for c in ("mpjpe", "pa_mpjpe", "pck150", "auc")}}
    if len(rows) > 1:
        table["round1_over_round0"] = rows[1]["mpjpe"] / rows[0]["mpjpe"]
        table["falls_every_round"] = all(b["mpjpe"] < a["mpjpe"] for a, b in zip(rows, rows[1:]))
    with atomic_path(args.table) as tmp:
        tmp.write_text(json.dumps(table, indent=2) + "\n")
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=COLUMNS)
    writer.writeheader()
    writer.writerows(rows)
    with atomic_path(args.plot) as tmp:
        tmp.write_text(buffer.getvalue())
    plot_rounds(rows, oracle, args.figure)
    estimate, truth = read_store(args.estimate), read_store(args.test)
    name = next((n for n, s in zip(truth.names, truth.sources) if s == args.clip), truth.names[0])
    render_skeletons([estimate.sequence(name)["joints_3d_camera"], truth.sequence(name)["joints_3d_camera"]],
                     [f"round {len(rows) - 1} estimate", "ground truth"], args.gif,
                     fps=float(truth.sequence_fps()[truth.index(name)]), frame="camera")
    for row in rows:
        print(f"round {row['round']}: test P1 {row['mpjpe']:.1f} mm, P2 {row['pa_mpjpe']:.1f} mm")
    if "ablation" in table:
        a = table["ablation"]
        print(f"round {a['round']} without hallucination: test P1 {a['without_hallucination']['mpjpe']:.1f} mm "
              f"(with: {a['with_hallucination']['mpjpe']:.1f})")
    if oracle is not None:
        print(f"oracle: P1 {oracle['mpjpe']:.1f} mm; last round / oracle = {table['last_over_oracle']:.2f}")


if __name__ == "__main__":
    run(main)
