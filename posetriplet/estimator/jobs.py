"""File-to-file entry points of the estimator, shared by the CLI and the DVC stages.

- :func:`train_files` — 2D-3D pair store(s) (``project`` stage) -> checkpoint + metrics;
- :func:`train_supervised_files` — the supervised "oracle": real 3D mocap seen by fresh
  heuristic cameras per training window -> checkpoint + metrics;
- :func:`estimate_files` — 2D store or keypoint npz -> 3D store or npz with both the
  camera-frame estimate and the world-frame motion for the imitator.

Every output is written atomically and carries provenance.
"""

from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path

import numpy as np

from .. import skeleton
from ..config import Config, to_dict
from ..errors import InputError
from ..formats import load_motion
from ..motion import repair_low_confidence
from ..store import MotionSet, atomic_path, make_provenance, read_store, read_store_fields, write_store
from .augment import resolve_input_jitter
from .checkpoint import load_checkpoint, save_checkpoint
from .data import UnlabeledWindowSampler, WindowSampler, ray_slopes
from .distributed import barrier, ranks_from_environment
from .inference import estimate_sequences, evaluate_motion
from .train import TrainResult, build_model, train
from .world import camera_to_world_motion, has_extrinsics


def _json(path: str | Path | None, payload: dict) -> None:
    if path is None:
        return
    with atomic_path(path) as tmp:
        Path(tmp).write_text(json.dumps(payload, indent=2, default=float) + "\n")


def _evaluator(test: MotionSet | None, source):
    if test is None:
        return None
    return lambda model: {k: v for k, v in evaluate_motion(model, test, source).items() if k != "per_sequence"}


def _summary(result: TrainResult, model, test: MotionSet | None, source) -> dict:
    if not ranks_from_environment().is_main:
        test = None  # rank 0 evaluates
    out = {"steps": result.steps, "seconds": result.seconds, "history": result.history,
           "macs_per_frame": model.macs_per_frame(), "receptive_field": model.receptive_field}
    if test is not None:
        out["test"] = evaluate_motion(model, test, source)
    return out


def _settings(config: Config) -> dict:
    return {"estimator": to_dict(config.estimator), "train": to_dict(config.train),
            "camera": to_dict(config.camera), "project": to_dict(config.project), "seed": config.seed}


# --- training -----------------------------------------------------------------------------

def train_supervised(motion: MotionSet, config: Config, test: MotionSet | None = None, device=None,
                     progress: bool = True, source=None, real_2d: MotionSet | None = None
                     ) -> tuple[TrainResult, dict]:
    """Train the estimator on world-frame 3D ``motion`` with a fresh heuristic camera per window.
    ``real_2d`` (2D only) sizes ``train.input_jitter = "fit"``; nothing else of it is used."""
    from ..projector.heuristic import ProjectedWindowSampler

    if "joints_3d" not in motion.frames:
        raise InputError(source, "no joints_3d (world-frame 3D motion) to train on")
    est, tc, pc = config.estimator, config.train, config.project
    rf = est.receptive_field

    def sampler(seed):
        return ProjectedWindowSampler.from_motion(motion, rf, camera=config.camera, seed=seed,
                                                  bone_global=pc.bone_global, bone_per_bone=pc.bone_per_bone)

    model = build_model(est, sampler([tc.seed, 1]), tc.seed, device)
    tc = _resolve_jitter(tc, sampler, real_2d, rf)
    result = train(model, sampler([tc.seed, 2]), tc, _evaluator(test, "test"), progress)
    return result, {**_summary(result, model, test, "test"), "input_jitter": tc.input_jitter}


def train_pairs(pairs: MotionSet, config: Config, test: MotionSet | None = None, init=None, device=None,
                progress: bool = True, source=None, unlabeled: MotionSet | None = None, group_frames=None
                ) -> tuple[TrainResult, dict]:
    """Train on a 2D-3D pair set (fixed cameras), or — with ``train.cameras_per_sequence > 0``
    and world ``joints_3d`` in the pairs — on fresh heuristic cameras per window.
    ``init`` (a checkpoint path) warm-starts from earlier weights and normalisation;
    ``unlabeled`` (real 2D) adds the self-supervised terms (``train.unlabeled_batch_size``)."""
    est, tc = config.estimator, config.train
    if tc.cameras_per_sequence > 0 and "joints_3d" in pairs.frames:
        from ..projector.heuristic import ProjectedWindowSampler

        def sampler(seed):
            return ProjectedWindowSampler.from_motion(pairs, est.receptive_field, camera=config.camera, seed=seed,
                                                      group_frames=group_frames)
    else:
        def sampler(seed):
            return WindowSampler.from_motion(pairs, est.receptive_field, seed=seed, source=source,
                                             group_frames=group_frames)
    if init is not None:
        model, _ = load_checkpoint(init, device)
        if model.config.filter_widths != est.filter_widths or model.config.channels != est.channels:
            raise InputError(init, f"warm-start checkpoint has filter widths {model.config.filter_widths} and "
                                   f"{model.config.channels} channels; the config asks for "
                                   f"{est.filter_widths} and {est.channels}")
        model.config = dataclasses.replace(model.config, dropout=est.dropout, test_flip=est.test_flip,
                                           smoothing=est.smoothing, min_confidence=est.min_confidence,
                                           world=est.world, chunk_frames=est.chunk_frames,
                                           num_threads=est.num_threads)
        model.dropout = est.dropout
    else:
        model = build_model(est, sampler([tc.seed, 1]), tc.seed, device)
    real = None
    if unlabeled is not None and tc.unlabeled_batch_size > 0:
        real = UnlabeledWindowSampler.from_motion(unlabeled, est.receptive_field, seed=[tc.seed, 4])
    tc = _resolve_jitter(tc, sampler, unlabeled, est.receptive_field)
    result = train(model, sampler([tc.seed, 2]), tc, _evaluator(test, "test"), progress, unlabeled=real,
                   warm_started=init is not None)
    return result, {**_summary(result, model, test, "test"), "input_jitter": tc.input_jitter}


def _resolve_jitter(tc, sampler, real_2d: MotionSet | None, receptive_field: int):
    """``tc`` with ``input_jitter = "fit"`` sized on windows of the labeled sampler and of the
    real 2D (its own samplers, so the training draws do not depend on it); as is otherwise."""
    if tc.input_jitter != "fit":
        return tc
    real = None if real_2d is None else UnlabeledWindowSampler.from_motion(real_2d, receptive_field,
                                                                            seed=[tc.seed, 7])
    return resolve_input_jitter(tc, sampler([tc.seed, 6]), real)


def read_unlabeled(path: str | Path) -> MotionSet:
    """The 2D side of a store — keypoints, confidences, intrinsics — and nothing else, so no
    3D or extrinsics can reach self-supervised training even when the store holds them."""
    available = set(read_store_fields(path))
    motion = read_store(path, fields=[f for f in ("joints_2d", "confidence") if f in available])
    keep = {k: v for k, v in motion.sequences.items() if k in ("fps", "camera_intrinsics", "camera_image_size")}
    return MotionSet(motion.names, motion.lengths, motion.frames, keep, motion.sources, motion.fps)


def train_files(pairs_paths: list[str | Path], out: str | Path, config: Config, *, test_path=None,
                init=None, unlabeled_path=None, metrics_out=None, round: int | None = None, stage: str = "train",
                progress: bool = True) -> dict:
    """:func:`train_pairs` from pair store(s) to a checkpoint (and a metrics JSON)."""
    sets = [read_store(p) for p in pairs_paths]
    if not sets:
        raise InputError(None, "no pair stores to train on")
    for path, s in zip(pairs_paths, sets):
        for field in ("joints_2d", "joints_3d_camera"):
            if field not in s.frames:
                raise InputError(path, f"no {field}: not a 2D-3D pair store (run the project stage)")
    # An empty store (a round whose re-imitation kept nothing) adds no window.
    kept = [(p, s) for p, s in zip(pairs_paths, sets) if len(s)]
    if not kept:
        raise InputError(pairs_paths[0], "every pair store is empty: nothing to train on")
    sets = [s for _, s in kept]
    common = set.intersection(*(set(s.frames) for s in sets))
    seqs = set.intersection(*(set(s.sequences) for s in sets))
    sets = [MotionSet(s.names if len(sets) == 1 else [f"{i}:{n}" for n in s.names], s.lengths,
                      {k: v for k, v in s.frames.items() if k in common},
                      {k: v for k, v in s.sequences.items() if k in seqs}, s.sources, s.fps)
            for i, s in enumerate(sets)]
    groups = None
    if config.train.balance_stores and len(sets) > 1:
        if config.train.balance_by == "round":
            rounds = [(s.attrs.get("provenance") or {}).get("round") for _, s in kept]
            sets, groups = _grouped_by_round(rounds, sets)
        else:
            groups = [s.num_frames for s in sets]
    pairs = MotionSet.concatenate(sets)
    test = read_store(test_path) if test_path is not None else None
    unlabeled = read_unlabeled(unlabeled_path) if unlabeled_path is not None else None
    result, summary = train_pairs(pairs, config, test, init, progress=progress, source=pairs_paths[0],
                                  unlabeled=unlabeled, group_frames=groups)
    inputs = {f"pairs{i}": p for i, p in enumerate(pairs_paths)}
    if unlabeled_path is not None:
        inputs["unlabeled"] = unlabeled_path
    if test_path is not None:
        inputs["test"] = test_path
    if init is not None:
        inputs["init"] = init
    ranks = ranks_from_environment()
    if ranks.is_main:  # under torchrun the replicas are identical: rank 0 writes
        summary["processes"] = ranks.world_size
        save_checkpoint(out, result.model, _settings(config), round, result.history,
                        {"provenance": make_provenance(stage, _settings(config), inputs, round),
                         "test": summary.get("test")})
        _json(metrics_out, summary)
    barrier(ranks)
    return summary


def _grouped_by_round(rounds: list, sets: list[MotionSet]) -> tuple[list[MotionSet], list[int]]:
    """``sets`` reordered so that the stores of one round (``rounds``: each store's provenance
    round, or ``None``) are adjacent, and the frame count of each round's group (a store without
    a round is a group of its own)."""
    keys = [(0, r) if isinstance(r, int) else (1, i) for i, r in enumerate(rounds)]
    order = sorted(range(len(sets)), key=lambda i: keys[i])  # stable: a round's stores keep their order
    groups: list[int] = []
    for n, i in enumerate(order):
        if n and keys[i] == keys[order[n - 1]]:
            groups[-1] += sets[i].num_frames
        else:
            groups.append(sets[i].num_frames)
    return [sets[i] for i in order], groups


def _test_views(test: MotionSet, config: Config, source) -> MotionSet:
    """A test set as given when it has 2D input; world 3D motion alone (a BVH, a mocap
    store) seen by one seeded virtual camera per sequence (``config.camera``), so that held-out
    mocap can score the oracle."""
    from ..camera import CameraSampler
    from ..views import view_motion

    if "joints_2d" in test.frames:
        return test
    if "joints_3d" not in test.frames:
        raise InputError(source, "the test motion has neither 2D keypoints nor world 3D joints to view")
    sampler = CameraSampler(config.camera, seed=np.random.default_rng([config.train.seed, 3]))
    try:
        return view_motion(test, sampler)
    except ValueError as e:
        raise InputError(source, str(e).splitlines()[0])


def train_supervised_files(mocap_path: str | Path, out: str | Path, config: Config, *, test_path=None,
                           exclude: tuple[str, ...] = (), metrics_out=None, progress: bool = True,
                           real_2d_path=None) -> dict:
    """The oracle from files: 3D mocap (any file :func:`~posetriplet.formats.load_motion`
    reads: store, keypoint npz with ``poses_3d``, demo npz, BVH, AMC, a mocap folder) minus the
    ``exclude``\\ d source clips -> checkpoint (+ metrics JSON). ``test_path`` is 2D input
    with camera-frame 3D, or world 3D motion, which one seeded virtual camera per sequence
    turns into such pairs. ``real_2d_path``: 2D keypoints (only their 2D is read) that size
    ``train.input_jitter = "fit"``."""
    motion = load_motion(mocap_path)
    if exclude:
        unknown = set(exclude) - set(motion.sources)
        if unknown:
            raise InputError(mocap_path, f"no clip(s) named {', '.join(sorted(unknown))} to exclude")
        motion = motion.select(np.array([s not in set(exclude) for s in motion.sources]))
        if not len(motion):
            raise InputError(mocap_path, "every clip is excluded")
    test = _test_views(load_motion(test_path), config, test_path) if test_path is not None else None
    start = time.perf_counter()
    real_2d = read_unlabeled(real_2d_path) if real_2d_path is not None else None
    result, summary = train_supervised(motion, config, test, progress=progress, source=mocap_path, real_2d=real_2d)
    summary["wall_seconds"] = time.perf_counter() - start
    inputs = {"mocap": mocap_path, **({"test": test_path} if test_path is not None else {}),
              **({"real_2d": real_2d_path} if real_2d_path is not None else {})}
    ranks = ranks_from_environment()
    if ranks.is_main:
        summary["processes"] = ranks.world_size
        save_checkpoint(out, result.model, _settings(config), None, result.history,
                        {"provenance": make_provenance("train-supervised", _settings(config), inputs),
                         "test": summary.get("test"), "excluded_clips": list(exclude)})
        _json(metrics_out, summary)
    barrier(ranks)
    return summary


# --- estimation ---------------------------------------------------------------------------

def humanoid_body(config: Config) -> tuple[np.ndarray, float]:
    """The humanoid's 16 bone lengths and planted-ankle height (from ``imitator.humanoid``)."""
    humanoid = config.imitator.humanoid
    lengths = humanoid.bone_lengths
    if lengths is None:
        from ..humanoid.model import DEFAULT_BONE_LENGTHS

        lengths = DEFAULT_BONE_LENGTHS
    return np.asarray(lengths, dtype=np.float64), float(humanoid.ankle_height)


def estimate_motion(model, motion: MotionSet, world_config=None, bone_lengths=None, source=None,
                    progress: bool = True) -> MotionSet:
    """3D of every sequence of a 2D motion set: ``joints_3d_camera`` (camera frame, absolute),
    ``joints_3d`` (world frame, Z up, feet on the ground, bones reset to ``bone_lengths``, or
    with ``world_config.body == "estimated"`` to the estimates' own mean bone lengths), the
    input's ``joints_2d``/``confidence``, and per-sequence cameras whose extrinsics relate the
    two frames (the input's when known, else the recovered ones). ``attrs["body"]`` records
    the bone lengths the world motion was rebuilt with and where they came from."""
    world_config = world_config or model.config.world
    lifted, repaired = motion, 0
    if model.config.min_confidence > 0 and "confidence" in motion.frames:
        joints_2d, repaired = repair_low_confidence(motion.frames["joints_2d"], motion.frames["confidence"],
                                                    motion.lengths, model.config.min_confidence)
        lifted = MotionSet(list(motion.names), motion.lengths, {**motion.frames, "joints_2d": joints_2d},
                           motion.sequences, list(motion.sources), motion.fps)
    slopes = np.split(ray_slopes(lifted, source), motion.offsets[1:-1])
    camera_frame = estimate_sequences(model, slopes, source, motion.names, progress=progress)
    body = None
    if bone_lengths is not None:
        # (unrounded: a body rebuilt from its record is the very body, to the bit)
        body = {"bone_lengths": np.asarray(bone_lengths, dtype=np.float64).tolist(), "from": "humanoid"}
        if world_config.body == "estimated":
            bone_lengths = skeleton.mean_bone_lengths(np.concatenate(camera_frame))
            body = {"bone_lengths": bone_lengths.tolist(), "from": "estimates"}
    rotations, translations, worlds, ups = [], [], [], []
    seq = motion.sequences
    for i, joints in enumerate(camera_frame):
        r = seq["camera_rotation"][i] if "camera_rotation" in seq else None
        t = seq["camera_translation"][i] if "camera_translation" in seq else None
        known = world_config.use_extrinsics and has_extrinsics(r, t)
        world, r_out, t_out, info = camera_to_world_motion(
            joints, r if known else None, t if known else None, bone_lengths, world_config)
        worlds.append(world)
        rotations.append(r_out)
        translations.append(t_out)
        ups.append(info["up"])
    frames = {"joints_3d_camera": np.concatenate(camera_frame).astype(np.float32),
              "joints_3d": np.concatenate(worlds).astype(np.float32),
              "joints_2d": motion.frames["joints_2d"]}
    if "confidence" in motion.frames:
        frames["confidence"] = motion.frames["confidence"]
    sequences = {k: v for k, v in seq.items() if k in ("fps", "camera_intrinsics", "camera_image_size")}
    sequences["camera_rotation"] = np.stack(rotations)
    sequences["camera_translation"] = np.stack(translations)
    attrs = {"up_direction": dict(zip(motion.names, ups)), "low_confidence_repaired": repaired}
    if body is not None and world_config.reset_bone_lengths:
        attrs["body"] = body
    return MotionSet(list(motion.names), motion.lengths, frames, sequences, list(motion.sources), motion.fps, attrs)


def estimate_files(model_path: str | Path, input_path: str | Path, out: str | Path, config: Config | None = None,
                   *, test_flip: bool | None = None, round: int | None = None, stage: str = "estimate",
                   progress: bool = True) -> MotionSet:
    """:func:`estimate_motion` from a checkpoint and a 2D store / keypoint npz to a store
    (``.zarr`` or a directory) or a keypoint npz (``poses_3d/<name>`` camera frame,
    absolute, with ``poses_3d_frame = "camera"``; ``poses_3d_world/<name>`` the world-frame
    motion; see ``docs/formats.md``).

    ``config`` (a profile) sets the test-time flip, chunking and world recovery; without
    one the checkpoint's own settings are used. The architecture always comes from the
    checkpoint.
    """
    model, payload = load_checkpoint(model_path)
    if config is not None:
        model.config = dataclasses.replace(model.config, test_flip=config.estimator.test_flip,
                                           smoothing=config.estimator.smoothing,
                                           min_confidence=config.estimator.min_confidence,
                                           chunk_frames=config.estimator.chunk_frames, world=config.estimator.world,
                                           num_threads=config.estimator.num_threads)
    if test_flip is not None:
        model.config = dataclasses.replace(model.config, test_flip=test_flip)
    lengths, ankle = humanoid_body(config or Config())
    world_config = model.config.world
    if world_config.ankle_height is None:
        world_config = dataclasses.replace(world_config, ankle_height=ankle)
    motion = load_motion(input_path)
    result = estimate_motion(model, motion, world_config, lengths, input_path, progress)
    out = Path(out)
    settings = {"estimator": to_dict(model.config), "checkpoint_round": payload.get("round")}
    provenance = make_provenance(stage, settings, {"model": model_path, "input": input_path}, round)
    if out.suffix == ".npz":
        from ..formats.keypoints import export_keypoints

        export_keypoints(result, out, poses_3d_frame="camera")
    else:
        write_store(out, result, provenance)
    return result
