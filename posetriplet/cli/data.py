"""Data commands: ``import``, ``inspect``, ``export``, ``evaluate``, ``render``.

``evaluate`` is :func:`posetriplet.evaluation.evaluate_motion` (its docstring gives the
protocol) on two motion files or stores. ``export``, ``evaluate`` and ``render`` read any
motion file (a store, a keypoint or demo npz, a BVH, an AMC with its ASF beside it, a
folder of mocap files) through :func:`posetriplet.formats.load_motion`.
"""

from __future__ import annotations

import argparse
import inspect
import json
import sys
from pathlib import Path


from ..errors import InputError
from ..formats import IMPORTERS, exporter, importer, load_motion
from ..store import atomic_path, make_provenance, summarize, write_store


def register(subparsers) -> None:
    p = subparsers.add_parser("import", help="convert a keypoint / mocap file into a motion store",
                              description="Convert FILE into a Zarr motion store (formats: docs/formats.md).")
    p.add_argument("file", type=Path, help="input file (bvh, asf-amc: also a folder of them)")
    p.add_argument("--format", required=True, dest="fmt", metavar="FMT", help=", ".join(sorted(IMPORTERS)))
    p.add_argument("--out", required=True, type=Path, help="output store (directory, e.g. x.zarr)")
    p.add_argument("--fps", type=float, help="frame rate of sequences the file gives none for "
                                             "(asf-amc: default 120; demo: the rate clips are resampled to)")
    p.add_argument("--max-gap", type=int, help="longest gap of missing keypoints (frames) interpolated")
    p.add_argument("--subjects", help="Human3.6M subjects to keep, comma separated (e.g. S9,S11)")
    p.add_argument("--no-cameras", dest="cameras", action="store_false", default=None,
                   help="vp3d-h36m-3d: one world-frame sequence per action instead of one per camera")
    p.add_argument("--skeleton", type=Path, help="asf-amc: the ASF file (default: the .asf beside each .amc)")
    p.add_argument("--units", choices=("auto", "m", "cm", "mm", "in", "cmu"),
                   help="bvh, asf-amc: the file's length unit; cmu = inches x 0.45, the "
                        "CMU database's (default auto: from the skeleton's size)")
    p.add_argument("--up", choices=("y", "z"), help="bvh, asf-amc: the file's up axis (default y)")
    p.add_argument("--joint-map", type=Path, help="bvh, asf-amc: JSON/YAML {h36m_joint: source joint} for "
                                                  "skeletons the built-in conventions do not know")
    p.add_argument("--resample", type=float, metavar="FPS", help="bvh, asf-amc: resample to this frame rate")
    p.set_defaults(func=cmd_import)

    p = subparsers.add_parser("inspect", help="summarise a motion store")
    p.add_argument("store", type=Path)
    p.add_argument("--json", action="store_true", help="print the summary as JSON")
    p.set_defaults(func=cmd_inspect)

    p = subparsers.add_parser("export", help="write motion in another format")
    p.add_argument("store", type=Path, help="a motion store or any motion file (docs/formats.md)")
    p.add_argument("--format", default="npz", dest="fmt", metavar="FMT", help="output format (default npz)")
    p.add_argument("--out", required=True, type=Path, help="output file")
    p.set_defaults(func=cmd_export)

    p = subparsers.add_parser("evaluate", help="pose-accuracy metrics of predictions against ground truth",
                              description=__doc__.split("\n\n")[1], formatter_class=argparse.RawTextHelpFormatter)
    p.add_argument("--pred", required=True, type=Path, help="predictions: a store or any motion file")
    p.add_argument("--gt", required=True, type=Path, help="ground truth: a store or any motion file "
                                                          "(BVH, AMC, npz, a mocap folder)")
    p.add_argument("--out", type=Path, help="also write the JSON here")
    p.set_defaults(func=cmd_evaluate)

    p = subparsers.add_parser("render", help="animate a sequence as a skeleton GIF")
    p.add_argument("store", type=Path, help="a motion store or any motion file (BVH, AMC, npz)")
    p.add_argument("--seq", required=True, help="sequence name (see `posetriplet inspect`)")
    p.add_argument("--out", required=True, type=Path, help="output .gif")
    p.add_argument("--compare", type=Path, help="a second store or motion file; its sequence of the same name "
                                                "is drawn beside")
    p.add_argument("--field", default="auto", choices=("auto", "joints_3d", "joints_3d_camera", "joints_2d"),
                   help="what to draw (auto: the first of joints_3d, joints_3d_camera, joints_2d all stores have)")
    p.add_argument("--max-frames", type=int, default=300, help="draw at most this many frames (default 300)")
    p.add_argument("--stride", type=int, default=1, help="draw every N-th frame")
    p.set_defaults(func=cmd_render)


# --- import / inspect / export ---------------------------------------------------------

def cmd_import(args) -> int:
    load = importer(args.fmt)
    given = {"fps": args.fps, "max_gap": args.max_gap, "subjects": args.subjects, "cameras": args.cameras,
             "skeleton": args.skeleton, "units": args.units, "up": args.up, "joint_map": args.joint_map,
             "resample": args.resample}
    given = {k: v for k, v in given.items() if v is not None}
    accepted = inspect.signature(load).parameters
    refused = [k for k in given if k not in accepted]
    if refused:
        flags = ", ".join("--" + ("no-cameras" if k == "cameras" else k.replace("_", "-")) for k in refused)
        raise InputError(args.file, f"format {args.fmt!r} does not take {flags}")
    motion = load(args.file, **given)
    inputs = {"file": args.file, **{k: given[k] for k in ("skeleton", "joint_map") if k in given}}
    provenance = make_provenance("import", {"format": args.fmt, **{k: str(v) if isinstance(v, Path) else v
                                                                    for k, v in given.items()}}, inputs)
    write_store(args.out, motion, provenance)
    print(f"{args.out}: {len(motion)} sequences, {motion.num_frames} frames, "
          f"fields {', '.join(motion.frames)}")
    return 0


def cmd_inspect(args) -> int:
    summary = summarize(args.store)
    print(json.dumps(summary, indent=2, default=str) if args.json else format_summary(summary))
    return 0


def format_summary(s: dict) -> str:
    """The human-readable form of :func:`posetriplet.store.summarize`."""
    fps = "mixed (see sequence fps)" if s["fps"] is None else f"{s['fps']:g}"
    seconds = f", {s['seconds']:.1f} s" if s.get("seconds") is not None else ""
    lines = [f"{s['path']}: motion store, schema v{s['schema_version']}",
             f"  {s['sequences']} sequences, {s['frames']} frames{seconds}, fps {fps}"]
    if s.get("length_frames"):
        L = s["length_frames"]
        lines.append(f"  length (frames): min {L['min']}, median {L['median']:g}, max {L['max']}")
    for title, key in (("frame arrays", "frame_arrays"), ("sequence arrays", "sequence_arrays")):
        lines.append(f"  {title}:")
        for name, a in s[key].items():
            shape = "(" + ", ".join(map(str, a["shape"])) + ")"
            stats = (f"  min {a['min']:.4g}  max {a['max']:.4g}  mean {a['mean']:.4g}" if "min" in a else "")
            lines.append(f"    {name:<20} {shape:<16} {a['dtype']:<8}{stats}")
    lines.append("  sequences: " + ", ".join(s["names"]))
    prov = s.get("provenance")
    if prov:
        lines.append(f"  provenance: stage {prov.get('stage')}, round {prov.get('round')}, "
                     f"config {prov.get('config_hash')}, code {prov.get('code_version')}")
        for key, inp in (prov.get("inputs") or {}).items():
            lines.append(f"    input {key}: {inp.get('path')} (hash {inp.get('hash')})")
    else:
        lines.append("  provenance: none recorded")
    return "\n".join(lines)


def cmd_export(args) -> int:
    write = exporter(args.fmt)
    motion = load_motion(args.store)
    write(motion, args.out)
    print(f"{args.out}: {len(motion)} sequences")
    return 0


# --- evaluate --------------------------------------------------------------------------

def cmd_evaluate(args) -> int:
    from ..evaluation import evaluate_motion  # imports torch-aware metrics only for this command

    result = evaluate_motion(load_motion(args.pred), load_motion(args.gt), args.pred, args.gt)
    result = {"pred": str(args.pred), "gt": str(args.gt), **result}
    if result["unmatched_pred"]:
        print(f"warning: {len(result['unmatched_pred'])} predicted sequence(s) have no ground truth "
              f"(e.g. {result['unmatched_pred'][0]!r}); they are not scored", file=sys.stderr)
    text = json.dumps(result, indent=2)
    if args.out:
        with atomic_path(args.out) as tmp:
            tmp.write_text(text + "\n")
    print(text)
    return 0


# --- render ----------------------------------------------------------------------------

def cmd_render(args) -> int:
    from ..render import render_keypoints_2d, render_skeletons

    stores = [args.store] + ([args.compare] if args.compare else [])
    motions = [load_motion(s) for s in stores]
    if args.field == "auto":
        shared = [f for f in ("joints_3d", "joints_3d_camera", "joints_2d") if all(f in m.frames for m in motions)]
        if not shared:
            raise InputError(stores[-1], "the inputs share no drawable field (joints_3d, joints_3d_camera, joints_2d)")
        field = shared[0]
    else:
        field = args.field
    sequences, titles, sizes, confidences, rates = [], [], [], [], []
    for path, motion in zip(stores, motions):
        if field not in motion.frames:
            raise InputError(path, f"has no {field}")
        try:
            i = motion.index(args.seq)
        except KeyError as e:
            raise InputError(path, e.args[0])
        seq = motion.sequence(i)
        sequences.append(seq[field])
        titles.append(f"{path.name}: {args.seq}")
        sizes.append(seq.get("camera_image_size"))
        confidences.append(seq.get("confidence"))
        rates.append(float(seq["fps"]) if "fps" in seq else float(motion.fps or 30.0))
    options = dict(max_frames=args.max_frames, stride=args.stride)
    if field == "joints_2d":
        render_keypoints_2d(sequences, titles, args.out, rates[0], image_sizes=sizes,
                            confidences=confidences, **options)
    else:
        render_skeletons(sequences, titles, args.out, rates[0],
                         frame="camera" if field == "joints_3d_camera" else "world", **options)
    print(f"{args.out}: {field} of {args.seq!r}, {len(stores)} panel(s)")
    return 0
