"""The stages of the pipeline as data, and the ``dvc.yaml`` they generate.

Each :class:`Stage` names its script, its arguments (artifact paths from
:mod:`pipeline.paths`), what it depends on and what it writes. Every stage takes
``--profile ${profile}`` from ``params.yaml`` and depends on the ``configs/`` folder,
so changing a profile re-runs what it configures.
"""

from __future__ import annotations

import dataclasses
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
    processes: int = 1
    """Processes of a data-parallel training stage (> 1: launched by torchrun)."""

    @property
    def cmd(self) -> str:
        launcher = "python" if self.processes <= 1 else \
            f"python -m torch.distributed.run --standalone --nproc_per_node={self.processes}"
        parts = [f"{launcher} {self.script}", "--profile ${profile}"]
        if self.round is not None:
            parts.append(f"--round {self.round}")
        parts += [f"--{k} {v}" if v != "" else f"--{k}" for k, v in self.args.items()]
        return " ".join(parts)

    def to_dvc(self) -> dict:
        entry: dict = {
            "cmd": self.cmd,
            "deps": [self.script, "stages/common.py", "configs", *CORE_CODE, *self.code, *self.deps],
            "params": ["profile", "overrides"],
            # Everything cached, logs and metrics too: after a kill, DVC's run cache restores a
            # finished stage's outputs instead of running it again (see README, "If a run was
            # interrupted").
            "outs": list(self.outs) + list(self.logs),
        }
        if self.metrics:
            entry["metrics"] = list(self.metrics)
        if self.plots:
            entry["plots"] = list(self.plots)
        return entry


ESTIMATOR_CODE = ("posetriplet/estimator", "stages/train.py")
IMITATOR_CODE = ("posetriplet/imitator", "posetriplet/humanoid", "posetriplet/metrics.py")
PROJECTOR_CODE = ("posetriplet/projector", "posetriplet/views.py")
HALLUCINATOR_CODE = ("posetriplet/hallucinator",)
EVALUATION_CODE = ("posetriplet/evaluation.py", "posetriplet/metrics.py")


TRAIN_ON = ("all", "current", "first+current")
"""Which rounds' pairs a round's estimator may train on (``Layout.train_on``)."""


@dataclass(frozen=True)
class Layout:
    """The round graph's shape (``params.yaml``): how many rounds, from which round the
    hallucinator joins, and which rounds' pairs a round's estimator trains on."""

    rounds: int = 4
    hallucinate_from: int = 2
    train_on: str = "all"
    """``all``: the pairs of every round so far; ``current``: the round's own;
    ``first+current``: round 0's procedural pairs and the round's own (the earlier rounds'
    pairs, made from worse estimates, left out)."""
    ablation: bool = True
    """Also train the first hallucinating round's estimator without the hallucinated pairs
    and score it (the table's ablation row)."""
    warm_start: bool = True
    """Round ``k >= 1``'s estimator starts from round ``k - 1``'s weights and input
    normalisation (``False``: trained from scratch, as the paper does)."""
    train_processes: int = 1
    """Processes each estimator training stage (``train_r*``, ``oracle``) runs on, data-parallel
    under torchrun (``posetriplet/estimator/distributed.py``); 1: one process."""

    @property
    def ablation_round(self) -> int | None:
        """The round that gets the without-hallucination ablation row (``None``: none)."""
        first = max(1, self.hallucinate_from)
        return first if self.ablation and first < self.rounds else None

    def __post_init__(self):
        if self.rounds < 1:
            raise ValueError(f"the pipeline needs at least one round, got {self.rounds}")
        if self.train_on not in TRAIN_ON:
            raise ValueError(f"train_on must be one of {', '.join(TRAIN_ON)}, got {self.train_on!r}")
        if self.train_processes < 1:
            raise ValueError(f"train_processes must be at least 1, got {self.train_processes}")


def prepare_stage() -> Stage:
    return Stage(
        name="prepare",
        script="stages/prepare.py",
        args={"train-out": str(paths.TRAIN_2D), "hidden-out": str(paths.TRAIN_3D_HIDDEN),
              "test-out": str(paths.TEST)},
        deps=("data/deepmimic_h36m17.npz",),
        outs=(str(paths.TRAIN_2D), str(paths.TRAIN_3D_HIDDEN), str(paths.TEST)),
        code=("posetriplet/formats/demo.py", "posetriplet/views.py", "posetriplet/motion.py",
              "posetriplet/detector.py"),
    )


def bootstrap_stage() -> Stage:
    return Stage(
        name="bootstrap", script="stages/bootstrap.py", round=0,
        args={"out": str(paths.bootstrap())}, outs=(str(paths.bootstrap()),),
        code=("posetriplet/imitator/bootstrap.py", "posetriplet/imitator/trajectories.py",
              "posetriplet/humanoid"))


def project_stage(name: str, k: int, motion, pairs, info) -> Stage:
    return Stage(
        name=name, script="stages/project.py", round=k,
        args={"motion": str(motion), "real-2d": str(paths.TRAIN_2D), "out": str(pairs), "info": str(info)},
        deps=(str(motion), str(paths.TRAIN_2D)), outs=(str(pairs),), logs=(str(info),), code=PROJECTOR_CODE)


def train_stage(name: str, k: int, pair_stores: tuple[str, ...], model, metrics, init=None,
                processes: int = 1) -> Stage:
    warm = {"init": str(init)} if init is not None else {}
    return Stage(
        name=name, script="stages/train.py", round=k, processes=processes,
        args={"pairs": " ".join(pair_stores), "unlabeled": str(paths.TRAIN_2D), **warm, "out": str(model),
              "metrics": str(metrics)},
        deps=(*pair_stores, str(paths.TRAIN_2D), *warm.values()), outs=(str(model),), logs=(str(metrics),),
        code=ESTIMATOR_CODE)


def evaluate_stage(name: str, k: int, model, estimate, metrics) -> Stage:
    return Stage(
        name=name, script="stages/evaluate.py", round=k,
        args={"model": str(model), "test": str(paths.TEST), "out": str(estimate), "metrics": str(metrics)},
        deps=(str(model), str(paths.TEST)), outs=(str(estimate),), metrics=(str(metrics),),
        code=ESTIMATOR_CODE + EVALUATION_CODE)


def round_stages(k: int, layout: Layout = Layout()) -> list[Stage]:
    """One dual-loop round.

    Round 0 has no estimator yet: the imitator makes procedural motion (the ``bootstrap``
    stage, no data) physical, and that is the first 3D data. Round ``k >= 1``: the
    previous estimator lifts the real 2D, the imitator (warm-started) makes it physically
    plausible; from round ``layout.hallucinate_from`` the hallucinator mixes that motion into
    new motion, which the imitator cleans again (``reimitate``, clean sequences only). The
    projector turns the round's motion into 2D-3D pairs, a new estimator trains on them (and,
    self-supervised, on the real 2D). ``evaluate`` scores it on the test split; ``diagnose``
    scores the round's generated data against the unlabeled clips' hidden 3D. Neither feeds
    anything back.
    """
    out: list[Stage] = []
    imitate_args = {"out": str(paths.imitated(k)), "policy-out": str(paths.policy(k)),
                    "metrics-out": str(paths.imitate_metrics(k))}
    if k == 0:
        imitate_args = {"reference": str(paths.bootstrap()), **imitate_args}
        imitate_deps: tuple[str, ...] = (str(paths.bootstrap()),)
    else:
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
    hallucinating = k >= 1 and k >= layout.hallucinate_from
    if hallucinating:
        init = {"init": str(paths.hallucinator(k - 1))} if k - 1 >= layout.hallucinate_from else {}
        out.append(Stage(
            name=f"hallucinate_r{k}", script="stages/hallucinate.py", round=k,
            args={"motion": str(paths.imitated(k)), "out": str(paths.hallucinated(k)),
                  "model-out": str(paths.hallucinator(k)), "metrics": str(paths.hallucinate_metrics(k)), **init},
            deps=(str(paths.imitated(k)),) + tuple(init.values()),
            outs=(str(paths.hallucinated(k)), str(paths.hallucinator(k))), logs=(str(paths.hallucinate_metrics(k)),),
            code=HALLUCINATOR_CODE))
        out.append(Stage(
            name=f"reimitate_r{k}", script="stages/imitate.py", round=k,
            args={"reference": str(paths.hallucinated(k)), "init-policy": str(paths.policy(k)),
                  "out": str(paths.reimitated(k)), "policy-out": str(paths.reimitate_policy(k)),
                  "metrics-out": str(paths.reimitate_metrics(k)), "keep-clean-only": ""},
            deps=(str(paths.hallucinated(k)), str(paths.policy(k))),
            outs=(str(paths.reimitated(k)), str(paths.reimitate_policy(k))), logs=(str(paths.reimitate_metrics(k)),),
            code=IMITATOR_CODE))
    out.append(project_stage(f"project_r{k}", k, paths.imitated(k), paths.pairs(k), paths.project_info(k)))
    if hallucinating:
        out.append(project_stage(f"project_hallucinated_r{k}", k, paths.reimitated(k), paths.hallucinated_pairs(k),
                                 paths.project_hallucinated_info(k)))
    rounds = {"all": range(k + 1), "current": (k,), "first+current": sorted({0, k})}[layout.train_on]
    imitated_pairs = tuple(str(paths.pairs(j)) for j in rounds)
    hallucinated_pairs = tuple(str(paths.hallucinated_pairs(j)) for j in rounds
                               if j >= 1 and j >= layout.hallucinate_from)
    init = paths.estimator(k - 1) if layout.warm_start and k >= 1 else None
    out.append(train_stage(f"train_r{k}", k, imitated_pairs + hallucinated_pairs, paths.estimator(k),
                           paths.train_metrics(k), init, layout.train_processes))
    if hallucinating and k == layout.ablation_round:
        # The same round without hallucination: what the hallucinator adds to the estimator.
        out.append(train_stage(f"train_without_hallucination_r{k}", k, imitated_pairs, paths.ablation_estimator(k),
                               paths.ablation_train_metrics(k), init, layout.train_processes))
        out.append(evaluate_stage(f"evaluate_without_hallucination_r{k}", k, paths.ablation_estimator(k),
                                  paths.ablation_test_estimate(k), paths.ablation_evaluation(k)))
    out.append(evaluate_stage(f"evaluate_r{k}", k, paths.estimator(k), paths.test_estimate(k), paths.evaluation(k)))
    diagnose_args = {"hidden": str(paths.TRAIN_3D_HIDDEN), "imitated": str(paths.imitated(k)),
                     "imitate-metrics": str(paths.imitate_metrics(k)), "policy": str(paths.policy(k)),
                     "out": str(paths.diagnosis(k))}
    diagnose_deps = [str(paths.TRAIN_3D_HIDDEN), str(paths.imitated(k)), str(paths.imitate_metrics(k)),
                     str(paths.policy(k))]
    if k >= 1:
        diagnose_args["estimated"] = str(paths.estimated(k))
        diagnose_deps.append(str(paths.estimated(k)))
    if k >= 1 and k >= layout.hallucinate_from:
        diagnose_args["reimitate-metrics"] = str(paths.reimitate_metrics(k))
        diagnose_args["hallucinate-metrics"] = str(paths.hallucinate_metrics(k))
        diagnose_args["hallucinator"] = str(paths.hallucinator(k))
        diagnose_deps += [str(paths.reimitate_metrics(k)), str(paths.hallucinate_metrics(k)), str(paths.hallucinator(k))]
    out.append(Stage(
        name=f"diagnose_r{k}", script="stages/diagnose.py", round=k, args=diagnose_args,
        deps=tuple(diagnose_deps), metrics=(str(paths.diagnosis(k)),),
        code=EVALUATION_CODE + IMITATOR_CODE + (HALLUCINATOR_CODE if hallucinating else ())))
    return out


def oracle_stage(processes: int = 1) -> Stage:
    return Stage(
        name="oracle", script="stages/oracle.py", processes=processes,
        args={"hidden": str(paths.TRAIN_3D_HIDDEN), "real-2d": str(paths.TRAIN_2D), "test": str(paths.TEST),
              "model-out": str(paths.ORACLE_MODEL), "estimate-out": str(paths.ORACLE_ESTIMATE),
              "metrics": str(paths.ORACLE_EVALUATION)},
        deps=(str(paths.TRAIN_3D_HIDDEN), str(paths.TRAIN_2D), str(paths.TEST)),
        outs=(str(paths.ORACLE_MODEL), str(paths.ORACLE_ESTIMATE)), metrics=(str(paths.ORACLE_EVALUATION),),
        code=ESTIMATOR_CODE + EVALUATION_CODE + ("posetriplet/projector",))


def report_stage(layout: Layout) -> Stage:
    rounds = layout.rounds
    last = rounds - 1
    evaluations = " ".join(str(paths.evaluation(k)) for k in range(rounds))
    diagnoses = " ".join(str(paths.diagnosis(k)) for k in range(rounds))
    ablation: dict[str, str] = {}
    if layout.ablation_round is not None:
        a = layout.ablation_round
        ablation = {"ablation": str(paths.ablation_evaluation(a)), "ablation-round": str(a)}
    return Stage(
        name="report", script="stages/report.py",
        args={"evaluations": evaluations, "diagnoses": diagnoses, "oracle": str(paths.ORACLE_EVALUATION),
              **ablation, "estimate": str(paths.test_estimate(last)),
              "test": str(paths.TEST), "table": str(paths.ROUNDS_TABLE), "plot": str(paths.ROUNDS_PLOT),
              "gif": str(paths.ROUNDS_GIF), "figure": str(paths.ROUNDS_FIGURE)},
        deps=tuple(str(paths.evaluation(k)) for k in range(rounds))
        + tuple(str(paths.diagnosis(k)) for k in range(rounds))
        + ((ablation["ablation"],) if ablation else ())
        + (str(paths.ORACLE_EVALUATION), str(paths.test_estimate(last)), str(paths.TEST)),
        outs=(str(paths.ROUNDS_GIF), str(paths.ROUNDS_FIGURE)), metrics=(str(paths.ROUNDS_TABLE),),
        plots=(str(paths.ROUNDS_PLOT),), code=("posetriplet/render.py",))


def stages(layout: Layout | int | None = None) -> list[Stage]:
    """Every stage of the pipeline, in dependency order (default layout: ``params.yaml``;
    an int is a number of rounds with the other settings from ``params.yaml``)."""
    if layout is None or isinstance(layout, int):
        base = configured_layout()
        layout = base if layout is None else dataclasses.replace(base, rounds=layout)
    out = [prepare_stage(), bootstrap_stage()]
    for k in range(layout.rounds):
        out += round_stages(k, layout)
    out.append(oracle_stage(layout.train_processes))
    return out + [report_stage(layout)]


def configured_layout() -> Layout:
    """The round graph's shape from ``params.yaml`` (read when dvc.yaml is generated)."""
    import yaml

    params = yaml.safe_load(PARAMS_YAML.read_text()) or {}
    defaults = Layout()
    return Layout(rounds=int(params.get("rounds", defaults.rounds)),
                  hallucinate_from=int(params.get("hallucinate_from", defaults.hallucinate_from)),
                  train_on=str(params.get("train_on", defaults.train_on)),
                  ablation=bool(params.get("ablation", defaults.ablation)),
                  warm_start=bool(params.get("warm_start", defaults.warm_start)),
                  train_processes=int(params.get("train_processes", defaults.train_processes)))


def configured_rounds() -> int:
    """``rounds`` from ``params.yaml``."""
    return configured_layout().rounds


def dvc_yaml() -> dict:
    """The ``dvc.yaml`` mapping for :func:`stages`."""
    names = [s.name for s in stages()]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise ValueError(f"duplicate stage names: {sorted(duplicates)}")
    plots = [{"Test error by round (mm)": {"x": "round", "y": {str(paths.ROUNDS_PLOT): ["mpjpe", "pa_mpjpe"]}}}]
    return {"stages": {s.name: s.to_dvc() for s in stages()}, "plots": plots}
