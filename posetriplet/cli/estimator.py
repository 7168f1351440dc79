"""Estimator commands: ``estimate`` (2D -> 3D) and ``train-supervised`` (the oracle).

``posetriplet estimate --model CKPT --input FILE --out FILE`` lifts 2D keypoints (a
keypoint ``.npz`` as in docs/formats.md, or a motion store) to 3D. A ``.npz`` output holds
``poses_3d/<name>`` (T, 17, 3) metres, camera frame, absolute (pose + trajectory), marked
``poses_3d_frame = "camera"``, and ``poses_3d_world/<name>`` the world-frame motion (Z up,
feet on the ground, bone lengths of the humanoid); any other output path is written as a
motion store with both.

``posetriplet train-supervised --mocap FILE --out CKPT`` trains the same estimator on real
3D motion (a store, a keypoint npz with ``poses_3d``, the demo mocap npz, a BVH file, an AMC
file with its ASF beside it, or a folder of BVH/AMC files) projected with a fresh heuristic
camera per training window: the upper bound of the self-supervised loop, and the way to use
3D data you have.
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("estimate", help="lift 2D keypoints to 3D with a trained estimator",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("--model", required=True, type=Path, help="estimator checkpoint (.pt)")
    p.add_argument("--input", required=True, type=Path, help="2D keypoints: keypoint .npz or motion store")
    p.add_argument("--out", required=True, type=Path, help="output .npz or motion store (.zarr)")
    p.add_argument("--profile", help="config profile for test-time flip, low-confidence repair and world recovery "
                                     "(default: the checkpoint's own settings)")
    p.add_argument("--no-flip", action="store_true", help="disable test-time flip averaging")
    p.set_defaults(func=cmd_estimate)

    p = subparsers.add_parser("train-supervised", help="train the estimator on 3D mocap (the oracle)",
                              description=__doc__.split("\n\n")[2])
    p.add_argument("--mocap", required=True, type=Path,
                   help="3D motion: store, keypoint npz, demo npz, BVH, AMC (.asf beside) or a folder of BVH/AMC files")
    p.add_argument("--out", required=True, type=Path, help="checkpoint to write (.pt)")
    p.add_argument("--profile", "--config", dest="profile", default="default",
                   help="config profile (smoke, default, paper or a YAML path)")
    p.add_argument("--test", type=Path, help="test motion: 2D input with camera-frame 3D, or world 3D (e.g. a "
                                             "held-out BVH) seen by one seeded virtual camera per sequence")
    p.add_argument("--exclude", default="", help="source clips to leave out, comma separated")
    p.add_argument("--real-2d", type=Path, help="a store of the 2D the model will be applied to: sizes the "
                                                "profile's train.input_jitter 'fit' (without it: no jitter)")
    p.add_argument("--steps", type=int, help="override train.steps")
    p.add_argument("--metrics-out", type=Path, help="metrics JSON (default: next to the checkpoint)")
    p.set_defaults(func=cmd_train_supervised)


def cmd_estimate(args) -> int:
    from ..config import load_config
    from ..estimator.jobs import estimate_files

    config = load_config(args.profile) if args.profile else None
    result = estimate_files(args.model, args.input, args.out, config, test_flip=False if args.no_flip else None)
    print(f"wrote {args.out}: {len(result)} sequences, {result.num_frames} frames")
    return 0


def cmd_train_supervised(args) -> int:
    import json

    from ..config import load_config
    from ..estimator.jobs import train_supervised_files

    overrides = {"train": {"steps": args.steps}} if args.steps is not None else None
    config = load_config(args.profile, overrides)
    metrics_out = args.metrics_out or args.out.with_name(args.out.stem + ".metrics.json")
    exclude = tuple(x for x in args.exclude.split(",") if x)
    summary = train_supervised_files(args.mocap, args.out, config, test_path=args.test, exclude=exclude,
                                     metrics_out=metrics_out, real_2d_path=args.real_2d)
    from ..estimator.distributed import ranks_from_environment

    if not ranks_from_environment().is_main:
        return 0  # under torchrun rank 0 reports
    brief = {k: summary[k] for k in ("steps", "wall_seconds", "macs_per_frame", "input_jitter")}
    if "test" in summary:
        brief["test"] = {k: round(v, 1) for k, v in summary["test"].items() if k != "per_sequence"}
    print(json.dumps(brief))
    print(f"wrote {args.out} and {metrics_out}")
    return 0
