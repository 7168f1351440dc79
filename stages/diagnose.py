"""DVC stage `diagnose`: a round's generated data scored against the unlabeled clips' hidden 3D.

Evaluation only: nothing the loop trains on reads its output. For the round's estimates
(rounds >= 1) and imitated motion: root-relative P1 / P2 and root error in the camera
frame (the imitated world motion goes back through the recovered extrinsics it carries),
and the world-recovery up error; the imitation's figures (zero-termination share, falls
per minute, residual force in body weights, foot skating, jitter against the reference,
fail-safe share, hinge-angle spread); from the hallucinating rounds, what the hallucinator
made and what re-imitation kept.
"""

import json

import numpy as np
from common import config_from, parser, run

from posetriplet.evaluation import against_hidden, camera_frame_joints, up_error_degrees
from posetriplet.store import atomic_path, read_store


def imitation_figures(metrics: dict, imitated) -> dict:
    rollout = metrics["rollout"]
    out = {k: rollout.get(k) for k in ("zero_termination_share", "falls_per_minute", "residual_force_body_weights",
                                       "foot_skating", "reference_foot_skating", "jitter", "reference_jitter",
                                       "ground_penetration", "floating")}
    out["tracking_mpjpe"] = 1000.0 * rollout["tracking_mpjpe"]
    jitter, ref = rollout.get("jitter"), rollout.get("reference_jitter")
    out["jitter_ratio"] = jitter / ref if jitter and ref else None
    if "fail_safe" in imitated.frames:
        out["fail_safe_share"] = float(np.mean(imitated.frames["fail_safe"]))
    if "qpos" in imitated.frames:
        out["hinge_angle_spread"] = float(imitated.frames["qpos"][:, 7:].std(axis=0).mean())
    out["sequences"], out["frames"] = len(imitated), imitated.num_frames
    return out


def inbetweening_errors(checkpoint_path, hidden) -> dict:
    """In-betweening error (mm: all joints, pose after root alignment, root) of the round's
    hallucinator against linear interpolation, on the unlabeled clips' hidden world 3D (one
    view each: the others hold the same motion), 10 context frames, gaps of 5, 15 and 30."""
    from posetriplet.hallucinator.checkpoint import load_checkpoint
    from posetriplet.hallucinator.evaluation import evaluate

    model = load_checkpoint(checkpoint_path).model.eval()
    first_view = [i for i, n in enumerate(hidden.names) if n.endswith("/cam0")] or list(range(len(hidden)))
    sequences = [np.asarray(hidden.sequence(i)["joints_3d"], dtype=np.float32) for i in first_view]
    out = {}
    for gap, entry in evaluate(model, sequences).items():
        out[gap] = {"windows": entry["windows"]}
        for method in ("model", "lerp"):
            if method in entry:
                out[gap][method] = {k: entry[method][k] for k in ("mpjpe", "pose", "root")}
    return out


def clean_motion_falls(policy_path, hidden, imitated, config) -> dict:
    """The paper's imitator column: falls (``rollout.count_falls``) of the round's policy
    imitating the unlabeled clips' clean ground-truth motion (one view each), on the body the
    round's imitation simulated (``imitated``'s)."""
    from posetriplet.humanoid.retarget import references_from_motion_set
    from posetriplet.imitator.checkpoint import load_checkpoint
    from posetriplet.imitator.imitate import reference_humanoid
    from posetriplet.imitator.rollout import count_falls, policy_of

    humanoid = reference_humanoid(imitated, config)
    views = [i for i, n in enumerate(hidden.names) if n.endswith("/cam0")] or list(range(len(hidden)))
    references = references_from_motion_set(hidden.select(views), humanoid, config.imitator.env.control_fps,
                                            source="hidden 3D")
    policy = policy_of(load_checkpoint(policy_path).model.eval())
    falls = count_falls(policy, references, config.imitator, humanoid=humanoid,
                        num_envs=config.imitate.rollout_envs)
    return {k: falls[k] for k in ("falls", "zero_fall_share", "falls_per_minute", "clips", "frames", "per_clip")}


def main():
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--hidden", required=True, help="the unlabeled clips' hidden 3D (prepare stage)")
    p.add_argument("--imitated", required=True, help="the round's imitated store")
    p.add_argument("--imitate-metrics", required=True, help="the round's imitate JSON")
    p.add_argument("--estimated", help="the round's estimates of the unlabeled 2D (rounds >= 1)")
    p.add_argument("--hallucinate-metrics", help="the round's hallucinate JSON (hallucinating rounds)")
    p.add_argument("--reimitate-metrics", help="the round's re-imitation JSON (hallucinating rounds)")
    p.add_argument("--hallucinator", help="the round's in-betweening checkpoint: scored on the hidden 3D")
    p.add_argument("--policy", help="the round's imitation policy: its falls on the clean hidden 3D are counted")
    p.add_argument("--out", required=True, help="diagnosis JSON to write")
    args = p.parse_args()
    hidden = read_store(args.hidden)
    imitated = read_store(args.imitated)
    result = {"round": args.round, "imitation": imitation_figures(json.load(open(args.imitate_metrics)), imitated)}
    if args.estimated:
        estimated = read_store(args.estimated)
        result["estimated"] = against_hidden(estimated.frames["joints_3d_camera"].astype(np.float64), estimated,
                                             hidden, args.estimated)
        result["estimated"]["up_error_deg"] = up_error_degrees(estimated, hidden)
        result["imitated"] = against_hidden(camera_frame_joints(imitated), imitated, hidden, args.imitated)
    if args.hallucinate_metrics:
        made = json.load(open(args.hallucinate_metrics))
        result["hallucination"] = {"training_steps": made.get("steps"), "training_seconds": made.get("seconds"),
                                   **(made.get("generation") or {})}
    if args.policy:
        result["imitation"]["clean_motion_falls"] = clean_motion_falls(args.policy, hidden, imitated, config_from(args))
    if args.hallucinator:
        result.setdefault("hallucination", {})["inbetweening_on_hidden_3d"] = inbetweening_errors(args.hallucinator,
                                                                                                  hidden)
    if args.reimitate_metrics:
        reimitation = json.load(open(args.reimitate_metrics))
        result["reimitation"] = {"kept_sequences": reimitation["kept_sequences"],
                                 "rolled_out_sequences": reimitation["rolled_out_sequences"],
                                 **{k: reimitation["rollout"].get(k) for k in
                                    ("zero_termination_share", "foot_skating", "jitter", "reference_jitter")},
                                 "kept": reimitation.get("kept", {})}
    with atomic_path(args.out) as tmp:
        tmp.write_text(json.dumps(result, indent=2) + "\n")
    line = f"round {args.round}: imitation zero-termination share {result['imitation']['zero_termination_share']:.2f}"
    if "estimated" in result:
        line += (f"; estimates P1 {result['estimated']['mpjpe']:.0f} mm, root {result['estimated']['root_error']:.0f} mm;"
                 f" imitated P1 {result['imitated']['mpjpe']:.0f} mm")
    print(line)


if __name__ == "__main__":
    run(main)
