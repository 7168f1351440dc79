"""The stages of the pipeline as data, and the ``dvc.yaml`` they generate.

Each :class:`Stage` names its script, its arguments (artifact paths from
:mod:`pipeline.paths`), what it depends on and what it writes. Every stage takes
``--profile ${profile}`` from ``params.yaml`` and depends on the ``configs/`` folder,
so changing a profile re-runs what it configures.
"""

from __future__ import annotations

from dataclasses import dataclass

from pathlib import Path

from . import paths

PARAMS_YAML = Path(__file__).resolve().parents[1] / "params.yaml"

#: Library code every stage imports.
CORE_CODE = ("posetriplet/store.py", "posetriplet/config.py", "posetriplet/skeleton.py",
             "posetriplet/camera.py")


@dataclass(frozen=True)
class Stage:
    """One DVC stage."""

    name: str
    script: str
    args: dict[str, str]
    deps: tuple[str, ...] = ()
    outs: tuple[str, ...] = ()
    metrics: tuple[str, ...] = ()
    logs: tuple[str, ...] = ()
    plots: tuple[str, ...] = ()
    code: tuple[str, ...] = ()
    round: int | None = None

    @property
    def cmd(self) -> str:
        parts = [f"python {self.script}", "--profile ${profile}"]
        if self.round is not None:
            parts.append(f"--round {self.round}")
        parts += [f"--{k} {v}" for k, v in self.args.items()]
        return " ".join(parts)

    def to_dvc(self) -> dict:
        entry: dict = {
            "cmd": self.cmd,
            "deps": [self.script, "stages/common.py", "configs", *CORE_CODE, *self.code, *self.deps],
            "params": ["profile"],
            "outs": list(self.outs) + [{log: {"cache": False}} for log in self.logs],
        }
        if self.metrics:
            entry["metrics"] = [{m: {"cache": False}} for m in self.metrics]
        if self.plots:
            entry["plots"] = [{p: {"cache": False}} for p in self.plots]
        return entry


ESTIMATOR_CODE = ("posetriplet/estimator", "stages/train.py")
IMITATOR_CODE = ("posetriplet/imitator", "posetriplet/humanoid", "posetriplet/metrics.py")
PROJECTOR_CODE = ("posetriplet/projector", "posetriplet/views.py")


def prepare_stage() -> Stage:
    return Stage(
        name="prepare",
        script="stages/prepare.py",
        args={"train-out": str(paths.TRAIN_2D), "test-out": str(paths.TEST)},
        deps=("data/deepmimic_h36m17.npz",),
        outs=(str(paths.TRAIN_2D), str(paths.TEST)),
        code=("posetriplet/formats/demo.py", "posetriplet/views.py", "posetriplet/motion.py"),
    )


def round_stages(k: int) -> list[Stage]:
    """One dual-loop round.

    Round 0 has no estimator yet: the imitator learns to follow random root paths, and
    that motion is the first 3D data. Round ``k >= 1``: the previous estimator lifts the
    real 2D, the imitator (warm-started) makes it physically plausible, and a new
    estimator trains on its projections. Each round ends with an evaluation on the test
    split.
    """
    out: list[Stage] = []
    imitate_args = {"out": str(paths.imitated(k)), "policy-out": str(paths.policy(k)),
                    "metrics-out": str(paths.imitate_metrics(k))}
    imitate_deps: tuple[str, ...] = ()
    if k >= 1:
        out.append(Stage(
            name=f"estimate_r{k}", script="stages/estimate.py", round=k,
            args={"model": str(paths.estimator(k - 1)), "input": str(paths.TRAIN_2D), "out": str(paths.estimated(k))},
            deps=(str(paths.estimator(k - 1)), str(paths.TRAIN_2D)),
            outs=(str(paths.estimated(k)),), code=ESTIMATOR_CODE))
        imitate_args = {"reference": str(paths.estimated(k)), "init-policy": str(paths.policy(k - 1)),
                        **imitate_args}
        imitate_deps = (str(paths.estimated(k)), str(paths.policy(k - 1)))
    out.append(Stage(
        name=f"imitate_r{k}", script="stages/imitate.py", round=k, args=imitate_args, deps=imitate_deps,
        outs=(str(paths.imitated(k)), str(paths.policy(k))), logs=(str(paths.imitate_metrics(k)),),
        code=IMITATOR_CODE))
    out.append(Stage(
        name=f"project_r{k}", script="stages/project.py", round=k,
        args={"motion": str(paths.imitated(k)), "real-2d": str(paths.TRAIN_2D), "out": str(paths.pairs(k)),
              "info": str(paths.project_info(k))},
        deps=(str(paths.imitated(k)), str(paths.TRAIN_2D)),
        outs=(str(paths.pairs(k)),), logs=(str(paths.project_info(k)),), code=PROJECTOR_CODE))
    train_args = {"pairs": str(paths.pairs(k)), "out": str(paths.estimator(k)),
                  "metrics": str(paths.train_metrics(k)), "test": str(paths.TEST)}
    train_deps = (str(paths.pairs(k)), str(paths.TEST))
    if k >= 1:
        train_args["init"] = str(paths.estimator(k - 1))
        train_deps += (str(paths.estimator(k - 1)),)
    out.append(Stage(
        name=f"train_r{k}", script="stages/train.py", round=k, args=train_args, deps=train_deps,
        outs=(str(paths.estimator(k)),), logs=(str(paths.train_metrics(k)),), code=ESTIMATOR_CODE))
    out.append(Stage(
        name=f"evaluate_r{k}", script="stages/evaluate.py", round=k,
        args={"model": str(paths.estimator(k)), "test": str(paths.TEST), "out": str(paths.test_estimate(k)),
              "metrics": str(paths.evaluation(k))},
        deps=(str(paths.estimator(k)), str(paths.TEST)),
        outs=(str(paths.test_estimate(k)),), metrics=(str(paths.evaluation(k)),),
        code=ESTIMATOR_CODE + ("posetriplet/evaluation.py", "posetriplet/metrics.py")))
    return out


def report_stage(rounds: int) -> Stage:
    last = rounds - 1
    evaluations = " ".join(str(paths.evaluation(k)) for k in range(rounds))
    imitations = " ".join(str(paths.imitate_metrics(k)) for k in range(rounds))
    return Stage(
        name="report", script="stages/report.py",
        args={"evaluations": evaluations, "imitations": imitations, "estimate": str(paths.test_estimate(last)),
              "test": str(paths.TEST), "table": str(paths.ROUNDS_TABLE), "plot": str(paths.ROUNDS_PLOT),
              "gif": str(paths.ROUNDS_GIF)},
        deps=tuple(str(paths.evaluation(k)) for k in range(rounds))
        + tuple(str(paths.imitate_metrics(k)) for k in range(rounds)) + (str(paths.test_estimate(last)),),
        outs=(str(paths.ROUNDS_GIF),), metrics=(str(paths.ROUNDS_TABLE),), plots=(str(paths.ROUNDS_PLOT),),
        code=("posetriplet/render.py",))


def stages(rounds: int | None = None) -> list[Stage]:
    """Every stage of the pipeline, in dependency order, for ``rounds`` dual-loop rounds
    (default: ``rounds`` in ``params.yaml``)."""
    rounds = configured_rounds() if rounds is None else rounds
    if rounds < 1:
        raise ValueError(f"the pipeline needs at least one round, got {rounds}")
    out = [prepare_stage()]
    for k in range(rounds):
        out += round_stages(k)
    return out + [report_stage(rounds)]


def configured_rounds() -> int:
    """``rounds`` from ``params.yaml`` (read when dvc.yaml is generated)."""
    import yaml

    params = yaml.safe_load(PARAMS_YAML.read_text()) or {}
    return int(params.get("rounds", 2))


def dvc_yaml() -> dict:
    """The ``dvc.yaml`` mapping for :func:`stages`."""
    names = [s.name for s in stages()]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise ValueError(f"duplicate stage names: {sorted(duplicates)}")
    plots = [{"Test error by round (mm)": {"x": "round", "y": {str(paths.ROUNDS_PLOT): ["mpjpe", "pa_mpjpe"]}}}]
    return {"stages": {s.name: s.to_dvc() for s in stages()}, "plots": plots}
