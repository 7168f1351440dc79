"""DVC stage `hallucinate`: imitated motion store -> in-betweening model + new motion store.

Trains the in-betweening model (``hallucinate`` section of the profile) on the round's
imitated motion, cut at its fail-safe frames (``--init`` warm-starts from the previous
round's checkpoint), then generates ``hallucinate.generate.num_sequences`` new sequences
from key frames of different clips, the model filling the frames between. The output
store (world ``joints_3d``, ``key_frame`` marks, the source of every key frame in its
attributes) is the reference of the `re-imitate` stage. ``--test`` adds in-betweening
errors on held-out 3D motion to the metrics.
"""

from common import config_from, parser, run

from posetriplet.hallucinator.jobs import hallucinate_files, summary_line


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--motion", required=True, help="imitated motion store (world joints_3d) to train on")
    p.add_argument("--out", required=True, help="motion store of the generated sequences to write")
    p.add_argument("--model-out", required=True, help="hallucinator checkpoint to write (.pt)")
    p.add_argument("--init", help="hallucinator checkpoint to warm-start from (the previous round's)")
    p.add_argument("--metrics", help="metrics JSON to write (training log, test errors, generation)")
    p.add_argument("--test", help="store or file with world joints_3d to report in-betweening errors on")
    args = p.parse_args()
    summary = hallucinate_files(args.motion, args.out, args.model_out, config_from(args), init=args.init,
                                metrics_out=args.metrics, test_path=args.test, round=args.round)
    print(f"wrote {args.out} and {args.model_out}: {summary_line(summary)}")


if __name__ == "__main__":
    run(main)
