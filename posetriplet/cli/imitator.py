"""Imitator commands: ``imitate`` (reference motion -> simulated store + policy + metrics).

``posetriplet imitate --reference FILE --out STORE [--init-policy CKPT] [--profile P]`` runs the
same library call as the DVC ``imitate`` stage. The reference is any motion with world 3D
joints: a store, a keypoint npz with ``poses_3d``, the demo mocap npz, a BVH, an AMC with its
ASF beside it, or a folder of them. The policy checkpoint and the metrics JSON go next to
the output store unless ``--policy-out`` / ``--metrics-out`` say otherwise.
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "imitate", help="make reference motion physically plausible with the PPO imitator",
        description=__doc__.split("\n\n")[1])
    p.add_argument("--reference", type=Path, help="reference motion: store, npz, BVH, AMC or a mocap folder "
                                                             "(omit: round 0, random root paths)")
    p.add_argument("--out", required=True, type=Path, help="simulated motion store to write")
    p.add_argument("--init-policy", type=Path, help="warm-start from this policy checkpoint")
    p.add_argument("--profile", default="default", help="config profile (smoke, default, paper or a YAML path)")
    p.add_argument("--policy-out", type=Path, help="policy checkpoint to write (default: OUT.policy.pt)")
    p.add_argument("--metrics-out", type=Path, help="metrics JSON to write (default: OUT.metrics.json)")
    p.add_argument("--frames", type=int, help="override the PPO sample budget (0: roll out --init-policy only)")
    p.add_argument("--keep-clean-only", action="store_true", default=None,
                   help="keep only sequences imitated with zero terminations")
    p.add_argument("--video", type=Path, help="also render the first sequence beside its reference (GIF)")
    p.add_argument("--round", type=int, default=None, help="dual-loop round recorded in the provenance")
    p.set_defaults(func=cmd_imitate)


def _sibling(out: Path, suffix: str) -> Path:
    return out.with_name(out.name.removesuffix(".zarr") + suffix)


def cmd_imitate(args) -> int:
    from ..config import load_config
    from ..imitator.imitate import imitate_files

    overrides = {"ppo": {"budget": {"total_frames": args.frames}}} if args.frames is not None else None
    config = load_config(args.profile, overrides)
    policy_out = args.policy_out or _sibling(args.out, ".policy.pt")
    metrics_out = args.metrics_out or _sibling(args.out, ".metrics.json")
    result = imitate_files(args.reference, args.out, config, policy_out=policy_out, metrics_out=metrics_out,
                           init_policy=args.init_policy, keep_clean_only=args.keep_clean_only,
                           video=args.video, stage="cli imitate", round=args.round)
    s = result.metrics["rollout"]
    print(f"{args.out}: {len(result.motion)} of {result.metrics['rolled_out_sequences']} sequences, "
          f"zero-termination share {s['zero_termination_share']:.2f}, tracking MPJPE "
          f"{1000 * s['tracking_mpjpe']:.1f} mm, mean residual force {s['residual_force']:.1f} N; "
          f"policy {policy_out}, metrics {metrics_out}")
    return 0
