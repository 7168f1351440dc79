"""Retargeting accuracy and speed on the demo mocap.

For every clip of ``data/deepmimic_h36m17.npz`` (at its own frame rate): retarget the
17 world joints to ``qpos`` (:func:`posetriplet.humanoid.retarget.retarget`, analytic),
run forward kinematics, and measure the MPJPE against the input; the same with 20 mm
Gaussian jitter (per axis, seeded) added to the input, measured against the noisy input
and against the clean one. Also the time per frame of the retargeting alone and of
retargeting + velocities + FK (the whole ``reference_from_joints`` minus sanitising).
The humanoid is built from proportions fitted to the data (``Humanoid.from_motion``).

Continuity: each clip resampled to the imitator's 30 Hz as ``reference_from_joints`` does,
the largest step of any hinge angle between frames and the frames with a step over
``--step`` rad (a servo cannot follow 30 rad/s; the joint positions seldom move that fast).
``--stores`` counts the same over the sequences of motion stores (``joints_3d``, e.g. a
run's ``artifacts/round_1/estimated.zarr``).

    python benchmarks/retarget.py [--noise 0.02] [--mink] [--stores STORE ...]

``--mink`` also runs a numerical IK with ``mink`` (differential IK, QP per iteration,
joint limits; not a project dependency: install it elsewhere and put it on PYTHONPATH)
on a few clips, for the analytic-vs-mink comparison the issue asks for.

Prints one JSON object as the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import time

os.environ.setdefault("MUJOCO_GL", "disable")

import numpy as np  # noqa: E402

from posetriplet.humanoid import Humanoid  # noqa: E402
from posetriplet.humanoid.retarget import reference_from_joints, references_from_motion_set, retarget  # noqa: E402


def mink_retarget(humanoid, joints, iterations=30, tolerance=1e-4):
    """Per-frame differential IK with mink, warm-started from the previous frame."""
    import mink

    model = humanoid.model
    configuration = mink.Configuration(model)
    sites = [model.site(int(i)).name for i in humanoid.site_ids]
    tasks = [mink.FrameTask(name, "site", position_cost=1.0, orientation_cost=0.0) for name in sites]
    posture = mink.PostureTask(model, cost=1e-3)
    limits = [mink.ConfigurationLimit(model)]
    q = humanoid.standing_qpos()
    q[:3] = joints[0, 0]
    configuration.update(q)
    posture.set_target(q)
    out, iters = np.empty((len(joints), model.nq)), 0
    for t, frame in enumerate(joints):
        for task, p in zip(tasks, frame):
            task.set_target(mink.SE3.from_translation(p))
        previous = np.inf
        for _ in range(iterations):
            vel = mink.solve_ik(configuration, tasks + [posture], 1.0, "daqp", damping=1e-6, limits=limits)
            configuration.integrate_inplace(vel, 1.0)
            iters += 1
            err = np.linalg.norm(configuration.data.site_xpos[humanoid.site_ids] - frame, axis=-1).mean()
            if err < tolerance or previous - err < 0.1 * tolerance:  # converged or stalled
                break
            previous = err
        out[t] = configuration.q
        posture.set_target(configuration.q)
    return out, iters / len(joints)


def _hinge_steps(qpos: np.ndarray) -> np.ndarray:
    """Largest hinge-angle change per frame step ``(T - 1,)`` of one ``qpos`` sequence."""
    return np.abs(np.diff(qpos[:, 7:], axis=0)).max(axis=1)


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default="data/deepmimic_h36m17.npz")
    parser.add_argument("--noise", type=float, default=0.02, help="jitter std per axis (m)")
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--mink", action="store_true", help="compare with mink (must be importable)")
    parser.add_argument("--mink-clips", nargs="*", default=["walk", "kick", "dance_a", "cartwheel"])
    parser.add_argument("--step", type=float, default=1.0, help="a hinge step over this (rad per 30 Hz frame) counts")
    parser.add_argument("--stores", nargs="*", default=[], help="motion stores whose sequences to count too")
    args = parser.parse_args()
    data = np.load(args.data)
    clips = {str(n): data[n].astype(np.float64) for n in data["clip_names"]}
    fps = {str(n): float(f) for n, f in zip(data["clip_names"], data["fps"])}
    humanoid = Humanoid.from_motion(list(clips.values()))
    rng = np.random.default_rng(0)
    per_clip, frames = {}, 0
    clean_err, noisy_err, noisy_vs_clean, clamped = [], [], [], 0
    solve_times, total_times = [], []
    for name, joints in clips.items():
        report = {}
        for _ in range(args.repeats):
            start = time.perf_counter()
            qpos = retarget(joints, humanoid, report if not report else None)
            solve_times.append((time.perf_counter() - start) / len(joints))
        start = time.perf_counter()
        humanoid.velocity(qpos, 30.0)
        fk = humanoid.forward_kinematics(qpos)
        total_times.append(solve_times[-1] + (time.perf_counter() - start) / len(joints))
        noisy = joints + rng.normal(0.0, args.noise, joints.shape)
        fk_noisy = humanoid.forward_kinematics(retarget(noisy, humanoid))
        e = np.linalg.norm(fk - joints, axis=-1)
        clean_err.append(e)
        noisy_err.append(np.linalg.norm(fk_noisy - noisy, axis=-1))
        noisy_vs_clean.append(np.linalg.norm(fk_noisy - joints, axis=-1))
        clamped += report.get("clamped", 0)
        frames += len(joints)
        steps = _hinge_steps(reference_from_joints(joints, fps[name], humanoid, 30.0, name).qpos)
        per_clip[name] = {"mpjpe_mm": round(1000 * float(e.mean()), 3),
                          "max_mm": round(1000 * float(e.max()), 1),
                          "noisy_mpjpe_mm": round(1000 * float(noisy_err[-1].mean()), 1),
                          "clamped": report.get("clamped", 0),
                          "largest_hinge_step_rad": round(float(steps.max()), 2),
                          "frames_over_step": int((steps > args.step).sum()), "steps": len(steps)}
        print(f"{name:22s} {per_clip[name]}")
    cat = np.concatenate
    input_noise = float(np.mean(np.linalg.norm(rng.normal(0.0, args.noise, (100000, 3)), axis=-1)))
    out = {
        "frames": frames, "clips": len(clips),
        "mpjpe_mm": round(1000 * float(cat(clean_err).mean()), 3),
        "max_error_mm": round(1000 * float(cat(clean_err).max()), 1),
        "worst_clip_mpjpe_mm": max(v["mpjpe_mm"] for v in per_clip.values()),
        "noise_std_mm": 1000 * args.noise,
        "input_noise_mpjpe_mm": round(1000 * input_noise, 1),
        "noisy_mpjpe_vs_noisy_input_mm": round(1000 * float(cat(noisy_err).mean()), 1),
        "noisy_mpjpe_vs_clean_mm": round(1000 * float(cat(noisy_vs_clean).mean()), 1),
        "clamped_hinge_values": clamped,
        "retarget_ms_per_frame": round(1000 * float(np.median(solve_times)), 4),
        "retarget_fk_velocity_ms_per_frame": round(1000 * float(np.median(total_times)), 4),
        "frames_over_step_30hz": sum(v["frames_over_step"] for v in per_clip.values()),
        "steps_30hz": sum(v["steps"] for v in per_clip.values()),
        "step_rad": args.step,
        "load_average": os.getloadavg()[0],
    }
    if args.stores:
        from posetriplet.store import read_store

        out["stores"] = {}
        for path in args.stores:
            refs = references_from_motion_set(read_store(path), humanoid, 30.0, source=path)
            steps = [_hinge_steps(r.qpos) for r in refs]
            out["stores"][path] = {"sequences": len(refs), "steps": int(sum(len(s) for s in steps)),
                                   "frames_over_step": int(sum((s > args.step).sum() for s in steps))}
            print(f"{path}: {out['stores'][path]}")
    if args.mink:
        try:
            import mink  # noqa: F401
        except ImportError:
            out["mink"] = "not installed"
        else:
            errs, times, iters = [], [], []
            for name in args.mink_clips:
                joints = clips[name]
                start = time.perf_counter()
                qpos, it = mink_retarget(humanoid, joints)
                times.append((time.perf_counter() - start) / len(joints))
                iters.append(it)
                errs.append(np.linalg.norm(humanoid.forward_kinematics(qpos) - joints, axis=-1))
                analytic = 1000 * float(np.linalg.norm(humanoid.forward_kinematics(retarget(joints, humanoid))
                                                       - joints, axis=-1).mean())
                print(f"mink {name:12s} mpjpe {1000 * errs[-1].mean():.3f} mm (analytic {analytic:.3f} mm), "
                      f"{1000 * times[-1]:.2f} ms/frame, {it:.1f} iterations/frame")
            out["mink"] = {"clips": args.mink_clips,
                           "mpjpe_mm": round(1000 * float(np.concatenate(errs).mean()), 3),
                           "ms_per_frame": round(1000 * float(np.median(times)), 3),
                           "iterations_per_frame": round(float(np.mean(iters)), 1)}
    print(json.dumps(out))


if __name__ == "__main__":
    main()
