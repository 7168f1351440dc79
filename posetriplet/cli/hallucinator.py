"""Hallucinator commands: ``train-inbetween`` and ``inbetween`` (motion gap filling).

``posetriplet train-inbetween --mocap FILE --out CKPT [--profile P]`` trains the
in-betweening model (the ``hallucinate`` section of the profile) on world-frame 3D motion:
a motion store, a keypoint npz with ``poses_3d``, the demo mocap npz, or any other file
``posetriplet import`` reads.

``posetriplet inbetween --model CKPT --input FILE --out FILE`` fills every run of missing
(NaN) frames of the world-frame ``poses_3d/<name>`` (or ``poses_3d_world/<name>``) of a
keypoint npz, or of a store's ``joints_3d``; known frames are kept unchanged. A gap needs a
known frame on both sides and at most the model's ``gap_max`` frames; a frame with any
NaN coordinate is missing as a whole. An ``.npz`` output is the input file with the gaps
filled; any other path is written as a motion store.
"""

from __future__ import annotations

from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser("train-inbetween", help="train the motion in-betweening model on 3D motion",
                              description=__doc__.split("\n\n")[1])
    p.add_argument("--mocap", required=True, type=Path, help="3D motion: store, keypoint npz, demo mocap npz, ...")
    p.add_argument("--out", required=True, type=Path, help="checkpoint to write (.pt)")
    p.add_argument("--profile", "--config", dest="profile", default="default",
                   help="config profile (smoke, default, paper or a YAML path)")
    p.add_argument("--test", type=Path, help="3D motion to report in-betweening errors on")
    p.add_argument("--exclude", default="", help="source clips to leave out, comma separated")
    p.add_argument("--init", type=Path, help="warm-start from this hallucinator checkpoint")
    p.add_argument("--steps", type=int, help="override hallucinate.train.steps")
    p.add_argument("--metrics-out", type=Path, help="metrics JSON (default: next to the checkpoint)")
    p.set_defaults(func=cmd_train_inbetween)

    p = subparsers.add_parser("inbetween", help="fill missing (NaN) frames of 3D motion with the in-betweening model",
                              description=__doc__.split("\n\n")[2])
    p.add_argument("--model", required=True, type=Path, help="hallucinator checkpoint (.pt, from train-inbetween)")
    p.add_argument("--input", required=True, type=Path, help="keypoint .npz with world-frame poses_3d, or a store")
    p.add_argument("--out", required=True, type=Path, help="output .npz or motion store (.zarr)")
    p.add_argument("--noise", type=float, default=0.0,
                   help="scale of the model's noise input (0: the deterministic in-between; 1: a random sample)")
    p.add_argument("--seed", type=int, default=0, help="seed of the noise")
    p.set_defaults(func=cmd_inbetween)


def cmd_train_inbetween(args) -> int:
    import json

    from ..config import load_config
    from ..hallucinator.jobs import summary_line, train_inbetween_files

    overrides = {"hallucinate": {"train": {"steps": args.steps}}} if args.steps is not None else None
    config = load_config(args.profile, overrides)
    metrics_out = args.metrics_out or args.out.with_name(args.out.stem + ".metrics.json")
    exclude = tuple(x for x in args.exclude.split(",") if x)
    summary = train_inbetween_files(args.mocap, args.out, config, test_path=args.test, exclude=exclude,
                                    init=args.init, metrics_out=metrics_out)
    print(json.dumps({"steps": summary["steps"], "wall_seconds": round(summary["wall_seconds"], 1),
                      "clean_frames": summary["training"]["clean_frames"]}))
    print(summary_line(summary))
    print(f"wrote {args.out} and {metrics_out}")
    return 0


def cmd_inbetween(args) -> int:
    from ..hallucinator.jobs import inbetween_files

    if args.noise < 0:
        from ..errors import InputError

        raise InputError("--noise", f"must be at least 0, got {args.noise}")
    report = inbetween_files(args.model, args.input, args.out, noise=args.noise, seed=args.seed)
    gaps = sum(len(r["gaps"]) for r in report["sequences"].values())
    note = f"; dropped fields holding NaN: {', '.join(report['dropped_fields'])}" if report["dropped_fields"] else ""
    print(f"wrote {args.out}: {len(report['sequences'])} sequences, {gaps} gaps, "
          f"{report['filled_frames']} frames filled{note}")
    return 0
