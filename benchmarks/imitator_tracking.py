"""Tracking of clean demo motion the policy did not train on: learned policy against the controller it is cloned from.

The demo mocap (``data/deepmimic_h36m17.npz``, at 30 Hz, on the humanoid fitted to it: clean mocap
comes with its subject) is split by clip: ``--held-out`` clips are never trained on, the others are.

1. the no-learning controller (PD tracking + PD root wrench,
   :class:`posetriplet.imitator.baseline.BaselinePolicy`, the profile's ``imitator.controller``,
   e.g. how much of the root force its legs carry; ``--gravity-fraction`` overrides its gravity
   feed-forward) plays every clip once with fail-safe resets;
2. a policy is trained with PPO on the training clips for ``--minutes`` of wall-clock time
   (behaviour cloning of that controller first, when the profile's ``ppo.pretrain.frames`` is set;
   the cloning counts against the time budget), then plays every clip once, deterministically;
3. with ``--noisy-minutes`` > 0, a noisy copy of the clips (isotropic Gaussian, ``--noise`` metres
   per axis, per joint and frame, seeded; ``--noise-smoothing`` frames of Gaussian smoothing in
   time, as the loop smooths its estimates) is imitated the way the loop imitates estimated motion:
   the policy is warm-started from step 2 and fine-tuned on the noisy training clips
   (``--noise-draws`` independent noise draws of each, so that it cannot learn one draw's jitter
   by heart), then plays the noisy clips (draw 0); the controller plays them too. Tracking a noisy reference is not the point of
   imitating it: the clean clip behind it is. So the noisy rows also give ``truth_mpjpe_mm`` and
   ``truth_p1_mm``, the imitated motion's error against the clean reference (every stored frame,
   fail-safe copies included), beside ``input_truth_p1_mm``, the noisy reference's own.

Reported for ``learned`` and ``baseline``, on the held-out clips (``held_out``) and on the training
clips (``trained_on``), clean (and noisy): ``tracking_mpjpe_mm`` (mean distance of the simulated world
joints to the reference's, fail-safe frames measured on the state that failed), ``tracking_p1_mm``
(the same root-relative: Human3.6M's P1), ``zero_termination_share``
and ``terminations`` (fail-safe resets of the profile's termination rule), ``falls`` and
``zero_fall_share`` (the paper's fall rule, :func:`posetriplet.imitator.rollout.count_falls`),
``residual_force_bw`` (mean residual root force norm / body weight), ``residual_torque_bw_m``
(mean residual root torque norm / body weight, in metres), ``fail_safe_share``,
``jitter_ratio`` and ``foot_skating_ratio`` (imitated / reference), ``ground_penetration_mm`` and
``floating_share`` beside the reference's own. Frame-weighted means.

Variants (the force trade-off): ``--override`` merges a JSON object into the profile, e.g.
``'{"imitator": {"env": {"root_force_scale": 0.5}, "reward": {"weights": {"residual_force": 0.3}}}}'``.

    python benchmarks/imitator_tracking.py [--minutes 20] [--noisy-minutes 0] [--profile default]
        [--held-out walker_turn_right1 punch ...] [--gravity-fraction 0.9] [--override JSON] [--out DIR]
        [--policy CKPT]   (evaluate a trained checkpoint instead of training)
        [--noisy-policy CKPT]   (evaluate this checkpoint on the noisy clips instead of fine-tuning)
        [--noise-draws 1]   (noise draws of the training clips fine-tuned on)
        [--frames N] [--noisy-frames N]   (budgets in PPO frames instead of --minutes / --noisy-minutes)
        [--hallucinated N]   (train on N hallucinated sequences too, see below)

With ``--hallucinated N`` the profile's hallucinator is trained on the training clips (clean
mocap; the loop trains it on imitated estimates) and generates ``N`` sequences in-betweened from
key frames of different training clips (``hallucinate.generate``, ``num_sequences`` = N), which
join the clean training bank (cloning and PPO): new motion, not a copy of a clip trained on. The
held-out clips are never seen by the hallucinator either.

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import time
from pathlib import Path
from types import SimpleNamespace

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402
import torch  # noqa: E402

from posetriplet.config import load_config, to_dict  # noqa: E402
from posetriplet.formats.demo import load_demo_mocap  # noqa: E402
from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import references_from_motion_set  # noqa: E402
from posetriplet.imitator.baseline import BaselinePolicy  # noqa: E402
from posetriplet.imitator.batched_env import BatchedImitationEnv  # noqa: E402
from posetriplet.imitator.ppo import train_ppo  # noqa: E402
from posetriplet.imitator.rollout import count_falls, policy_of, rollout_references  # noqa: E402
from posetriplet.metrics import per_joint_error, root_relative  # noqa: E402
from posetriplet.store import MotionSet  # noqa: E402

#: Clips never trained on: walking turns, an upper-body motion, running, dancing.
HELD_OUT = ("walker_turn_right1", "walker_turn_left1", "punch", "run", "dance_b")


def ratio(a: float, b: float) -> float:
    return float(a / b) if b and np.isfinite(a) and np.isfinite(b) else float("nan")


def measure(rollout, falls) -> dict:
    s = rollout.summary
    return {
        "tracking_mpjpe_mm": 1000 * s["tracking_mpjpe"],
        "tracking_p1_mm": 1000 * s["tracking_mpjpe_root_relative"],
        "zero_termination_share": s["zero_termination_share"],
        "terminations": s["terminations"], "falls": falls["falls"], "zero_fall_share": falls["zero_fall_share"],
        "residual_force_bw": s["residual_force_body_weights"],
        "residual_torque_bw_m": s["residual_torque_body_weight_metres"], "fail_safe_share": s["fail_safe_share"],
        "jitter_ratio": ratio(s["jitter"], s["reference_jitter"]),
        "foot_skating_ratio": ratio(s["foot_skating"], s["reference_foot_skating"]),
        # the reference's own can be 0 (mocap rarely dips under the floor): both, not a ratio
        "ground_penetration_mm": 1000 * s["ground_penetration"],
        "reference_ground_penetration_mm": 1000 * s["reference_ground_penetration"],
        "floating_share": s["floating"], "reference_floating_share": s["reference_floating"],
        "diverged": s["diverged"], "per_clip": {r["name"]: {"terminations": r["terminations"],
                                                             "mpjpe_mm": round(1000 * r["tracking_mpjpe"], 1),
                                                             "force_bw": round(r["residual_force_body_weights"], 3)}
                                                for r in rollout.measured},
    }


def against_truth(names, sequences, truth: dict) -> dict:
    """World and root-relative (P1) error of each sequence's joints against ``truth[name]``,
    frame-weighted, in mm."""
    world, relative, count = 0.0, 0.0, 0
    for name, joints in zip(names, sequences):
        joints = np.asarray(joints, dtype=np.float64)
        target = np.asarray(truth[name], dtype=np.float64)[:len(joints)]
        world += float(per_joint_error(joints, target).sum())
        relative += float(per_joint_error(root_relative(joints), root_relative(target)).sum())
        count += joints.shape[0] * joints.shape[1]
    return {"truth_mpjpe_mm": 1000 * world / count, "truth_p1_mm": 1000 * relative / count}


def noisy_copy(motion: MotionSet, sigma: float, seed: int, smoothing: float = 0.0, suffix: str = "") -> MotionSet:
    from scipy.ndimage import gaussian_filter1d

    rng = np.random.default_rng(seed)
    joints = motion.frames["joints_3d"].astype(np.float64)
    noisy = joints + rng.normal(0.0, sigma, joints.shape)
    if smoothing > 0:  # per sequence, as the estimator smooths its estimates
        noisy = np.concatenate([gaussian_filter1d(part, smoothing, axis=0, mode="nearest")
                                for part in np.split(noisy, np.cumsum(motion.lengths)[:-1])])
    return MotionSet([name + suffix for name in motion.names], motion.lengths, {"joints_3d": noisy.astype(np.float32)},
                     {"fps": motion.sequence_fps()}, fps=motion.fps)


def hallucinated_references(motion: MotionSet, config, count: int, humanoid, fps: float):
    """``count`` sequences hallucinated from ``motion``'s clips by the profile's hallucinator,
    trained on them, as references; and a summary (training and generation)."""
    from posetriplet.hallucinator.generate import hallucinate
    from posetriplet.hallucinator.jobs import train_model

    hc = config.hallucinate
    hc = dataclasses.replace(hc, generate=dataclasses.replace(hc.generate, num_sequences=count))
    start = time.perf_counter()
    result, clips, summary = train_model(motion, hc, progress=False, source="trained_on clips")
    generated = hallucinate(result.model, clips, hc, hc.train.fps, source="trained_on clips")
    refs = references_from_motion_set(generated, humanoid, fps, source="hallucinated")
    return refs, {"sequences": len(generated), "frames": int(generated.num_frames),
                  "clips_trained_on": len(clips), "steps": summary["steps"],
                  "seconds": time.perf_counter() - start}


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--profile", default="default")
    parser.add_argument("--minutes", type=float, default=20.0, help="wall-clock training budget")
    parser.add_argument("--frames", type=int, default=0,
                        help="training budget in PPO frames instead of --minutes (independent of the "
                             "machine's speed, so runs may share it)")
    parser.add_argument("--noisy-minutes", type=float, default=0.0, help="fine-tuning budget on the noisy clips")
    parser.add_argument("--noisy-frames", type=int, default=0,
                        help="fine-tuning budget on the noisy clips in PPO frames instead of minutes "
                             "(independent of the machine's speed)")
    parser.add_argument("--noise", type=float, default=0.02, help="jitter std per axis (m)")
    parser.add_argument("--noise-smoothing", type=float, default=0.0,
                        help="Gaussian smoothing in time of the noisy clips, in frames (the loop smooths "
                             "its estimates by estimator.smoothing, 1 frame, before imitating them)")
    parser.add_argument("--noise-draws", type=int, default=1,
                        help="independent noise draws of each training clip in the noisy fine-tune "
                             "(draw 0 is the one every noisy row is scored on)")
    parser.add_argument("--held-out", nargs="*", default=list(HELD_OUT))
    parser.add_argument("--hallucinated", type=int, default=0,
                        help="hallucinated sequences (from the training clips) added to the clean training bank")
    parser.add_argument("--gravity-fraction", type=float, default=None,
                        help="gravity feed-forward of the controller compared with (default: the "
                             "profile's imitator.controller, which is also what is cloned or added)")
    parser.add_argument("--override", default="{}", help="JSON merged into the profile")
    parser.add_argument("--seed", type=int, default=None)
    parser.add_argument("--policy", default=None, help="evaluate this checkpoint instead of training one")
    parser.add_argument("--noisy-policy", default=None,
                        help="evaluate this checkpoint on the noisy clips instead of fine-tuning one")
    parser.add_argument("--out", default="artifacts/benchmarks/imitator_tracking")
    args = parser.parse_args()
    if args.noise_draws < 1:
        raise SystemExit(f"--noise-draws must be at least 1, got {args.noise_draws}")
    out_dir = Path(args.out)
    out_dir.mkdir(parents=True, exist_ok=True)
    load_before = os.getloadavg()
    overrides = json.loads(args.override)
    budget = {"ppo": {"budget": {"max_minutes": 0.0, "total_frames": args.frames} if args.frames else
                      {"max_minutes": args.minutes, "total_frames": 10 ** 9}}}
    config = load_config(args.profile, _merge(overrides, budget))
    seed = config.seed if args.seed is None else args.seed
    sim = config.imitator
    demo = load_demo_mocap(args.data, fps=sim.env.control_fps)
    humanoid = Humanoid.from_motion(demo.split("joints_3d"), sim.humanoid)
    unknown = sorted(set(args.held_out) - set(demo.names))
    if unknown:
        raise SystemExit(f"unknown clips {unknown}; the demo has {demo.names}")
    held = [i for i, n in enumerate(demo.names) if n in args.held_out]
    train = [i for i, n in enumerate(demo.names) if n not in args.held_out]
    sets = {"held_out": demo.select(held), "trained_on": demo.select(train)}
    clean = {k: references_from_motion_set(m, humanoid, sim.env.control_fps, source=k) for k, m in sets.items()}
    hallucinated = []
    if args.hallucinated < 0:
        raise SystemExit(f"--hallucinated must be at least 0, got {args.hallucinated}")
    if args.hallucinated:
        hallucinated, result_hallucination = hallucinated_references(sets["trained_on"], config, args.hallucinated,
                                                                     humanoid, sim.env.control_fps)
    noisy = {}
    if args.noisy_minutes > 0 or args.noisy_frames > 0 or args.noisy_policy:
        noisy = {k: references_from_motion_set(noisy_copy(m, args.noise, seed=0, smoothing=args.noise_smoothing), humanoid, sim.env.control_fps,
                                               source=f"noisy {k}") for k, m in sets.items()}
    noisy_training = noisy.get("trained_on", [])
    for draw in range(1, args.noise_draws if noisy and not args.noisy_policy else 1):  # only a fine-tune uses them
        noisy_training = noisy_training + references_from_motion_set(
            noisy_copy(sets["trained_on"], args.noise, seed=draw, smoothing=args.noise_smoothing,
                       suffix=f"#{draw}"), humanoid, sim.env.control_fps, source=f"noisy trained_on draw {draw}")
    envs = config.imitate.rollout_envs
    controller_config = sim.controller if args.gravity_fraction is None else \
        dataclasses.replace(sim.controller, gravity_fraction=args.gravity_fraction)

    def controller(env):
        return BaselinePolicy(env.task, controller_config)

    def baseline(env):
        # With env.base_controller the environment adds the controller itself: zero action.
        if sim.env.base_controller:
            return lambda td: torch.zeros(td.shape[0], env.action_size)
        return controller(env)

    truth = {k: {r.name: r.joints for r in refs} for k, refs in clean.items()}

    def play(refs, policy=None, make_policy=None, split=None):
        kw = dict(humanoid=humanoid, num_envs=envs, progress=False, make_policy=make_policy)
        rollout = rollout_references(policy, refs, sim, **kw)
        measured = measure(rollout, count_falls(policy, refs, sim, **kw))
        if split is not None:  # a noisy reference: also against the clean clip behind it
            measured.update(against_truth(rollout.motion.names, rollout.motion.split("joints_3d"), truth[split]))
            measured["input_truth_p1_mm"] = against_truth([r.name for r in refs], [r.joints for r in refs],
                                                          truth[split])["truth_p1_mm"]
        return measured

    t = time.perf_counter()
    result = {"baseline": {k: {"clean": play(r, make_policy=baseline)} for k, r in clean.items()}}
    for k, r in noisy.items():
        result["baseline"][k]["noisy"] = play(r, make_policy=baseline, split=k)
    result["baseline"]["seconds"] = time.perf_counter() - t

    def env_on(refs):
        return lambda n, s: BatchedImitationEnv(refs, sim, n, seed=s, humanoid=humanoid, mode="train")

    def log(r):
        force_term = r.get("reward_terms", {}).get("residual_force", float("nan"))
        print(f"batch {r['batch']:4d} frames {r['frames']:8d} reward {r['reward']:.3f} ep_len "
              f"{r['episode_length']:.0f} force-term {force_term:.3f} fps {r['fps']:.0f}", flush=True)

    if args.policy:
        from posetriplet.imitator.checkpoint import load_checkpoint

        ckpt = load_checkpoint(args.policy)
        training = SimpleNamespace(model=ckpt.model, history=ckpt.history, frames=ckpt.frames, stopped_by="loaded",
                                   timing={k: float("nan") for k in ("total", "frames_per_second", "simulation",
                                                                     "policy", "advantage", "update")},
                                   pretrain=None)
    else:
        training = train_ppo(env_on(clean["trained_on"] + hallucinated), config.ppo, seed=seed,
                             checkpoint_path=out_dir / "policy.pt", run_config=to_dict(config), controller=controller,
                             log=log, progress=False)
    policy = policy_of(training.model.eval())
    result["learned"] = {k: {"clean": play(r, policy)} for k, r in clean.items()}
    finetune = None
    if noisy:
        if args.noisy_policy:
            from posetriplet.imitator.checkpoint import load_checkpoint

            tuned_model = load_checkpoint(args.noisy_policy).model
        else:
            noisy_config = dataclasses.replace(config.ppo, budget=dataclasses.replace(
                config.ppo.budget, max_minutes=0.0 if args.noisy_frames else args.noisy_minutes,
                total_frames=args.noisy_frames or config.ppo.budget.total_frames))
            finetune = train_ppo(env_on(noisy_training), noisy_config, seed=seed + 1,
                                 init=args.policy or out_dir / "policy.pt",
                                 checkpoint_path=out_dir / "policy_noisy.pt", run_config=to_dict(config), log=log,
                                 progress=False)
            tuned_model = finetune.model
        tuned = policy_of(tuned_model.eval())
        for k, r in noisy.items():
            result["learned"][k]["noisy"] = play(r, tuned, split=k)

    history = training.history
    result.update({
        "machine": {"cpus": os.cpu_count(), "load_before": load_before, "load_after": os.getloadavg()},
        "profile": args.profile, "override": overrides, "gravity_fraction": args.gravity_fraction,
        "held_out_clips": [demo.names[i] for i in held], "trained_on_clips": [demo.names[i] for i in train],
        "budget_minutes": None if args.frames else args.minutes, "budget_frames": args.frames or None, "seed": seed,
        "training": {
            "ppo_frames": training.frames, "stopped_by": training.stopped_by, "seconds": training.timing["total"],
            "ppo_frames_per_second": training.timing["frames_per_second"],
            "time_split": {k: training.timing[k] for k in ("simulation", "policy", "advantage", "update")},
            "pretrain": training.pretrain, "batches": len(history),
            "reward_first_last": [history[0]["reward"], history[-1]["reward"]] if history else None,
            "residual_force_term_first_last": [h.get("reward_terms", {}).get("residual_force")
                                               for h in (history[0], history[-1])] if history else None,
        },
    })
    if hallucinated:
        result["hallucination"] = result_hallucination
    if finetune is not None:
        result["noisy_finetune"] = {"ppo_frames": finetune.frames, "seconds": finetune.timing["total"],
                                    "noise_m": args.noise, "noise_smoothing_frames": args.noise_smoothing,
                                    "noise_draws": args.noise_draws}
    for name in ("baseline", "learned"):
        for split in ("held_out", "trained_on"):
            s = result[name][split]["clean"]
            print(f"{name:8s} {split:10s} world {s['tracking_mpjpe_mm']:6.1f} mm  P1 {s['tracking_p1_mm']:5.1f} mm  "
                  f"zero-term "
                  f"{s['zero_termination_share']:.2f} ({s['terminations']})  falls {s['falls']}  "
                  f"force {s['residual_force_bw']:.2f} bw  torque {s['residual_torque_bw_m']:.3f} bw m  jitter x{s['jitter_ratio']:.2f}  "
                  f"skating x{s['foot_skating_ratio']:.2f}")
    (out_dir / "result.json").write_text(json.dumps(result, indent=2))
    print(json.dumps(result))


def _merge(a: dict, b: dict) -> dict:
    out = dict(a)
    for k, v in b.items():
        out[k] = _merge(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


if __name__ == "__main__":
    main()
