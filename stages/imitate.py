"""DVC stage `imitate`: reference motion store -> PPO (train or fine-tune) -> simulated motion store.

Writes the simulated store (world joints from the simulator, qpos/qvel, per-sequence termination
counts and physics metrics), the policy checkpoint and a metrics JSON. Without ``--reference`` it
runs round 0: the humanoid follows seeded random root paths. ``--keep-clean-only`` keeps only
sequences imitated with zero terminations (re-imitation of hallucinated motion).
"""

from common import config_from, parser, run

from posetriplet.imitator.imitate import imitate_files


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--reference", help="reference motion store (omit for round 0: random root paths)")
    p.add_argument("--out", required=True, help="simulated motion store to write")
    p.add_argument("--policy-out", required=True, help="policy checkpoint to write")
    p.add_argument("--metrics-out", required=True, help="metrics JSON to write")
    p.add_argument("--init-policy", help="warm-start from this checkpoint (the previous round's policy)")
    p.add_argument("--keep-clean-only", action="store_true", default=None,
                   help="keep only sequences with zero terminations")
    p.add_argument("--video", help="also render the first sequence beside its reference (GIF)")
    args = p.parse_args()
    config = config_from(args)
    result = imitate_files(args.reference, args.out, config, policy_out=args.policy_out,
                           metrics_out=args.metrics_out, init_policy=args.init_policy,
                           keep_clean_only=args.keep_clean_only, video=args.video, stage="imitate",
                           round=args.round)
    summary = result.metrics["rollout"]
    print(f"wrote {args.out}: {len(result.motion)} of {result.metrics['rolled_out_sequences']} sequences, "
          f"zero-termination share {summary['zero_termination_share']:.2f}, "
          f"tracking MPJPE {1000 * summary['tracking_mpjpe']:.1f} mm")


if __name__ == "__main__":
    run(main)
