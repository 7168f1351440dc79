"""The stages of the pipeline as data, and the ``dvc.yaml`` they generate.

Each :class:`Stage` names its script, its arguments (artifact paths from
:mod:`pipeline.paths`), what it depends on and what it writes. Every stage takes
``--profile ${profile}`` from ``params.yaml`` and depends on the ``configs/`` folder,
so changing a profile re-runs what it configures.
"""

from __future__ import annotations

from dataclasses import dataclass

from . import paths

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
            "outs": list(self.outs),
        }
        if self.metrics:
            entry["metrics"] = [{m: {"cache": False}} for m in self.metrics]
        if self.plots:
            entry["plots"] = [{p: {"cache": False}} for p in self.plots]
        return entry


def stages() -> list[Stage]:
    """Every stage of the pipeline, in dependency order."""
    return [
        Stage(
            name="prepare",
            script="stages/prepare.py",
            args={"train-out": str(paths.TRAIN_2D), "test-out": str(paths.TEST)},
            deps=("data/deepmimic_h36m17.npz",),
            outs=(str(paths.TRAIN_2D), str(paths.TEST)),
            code=("posetriplet/formats/demo.py", "posetriplet/views.py", "posetriplet/motion.py"),
        ),
    ]


def dvc_yaml() -> dict:
    """The ``dvc.yaml`` mapping for :func:`stages`."""
    names = [s.name for s in stages()]
    duplicates = {n for n in names if names.count(n) > 1}
    if duplicates:
        raise ValueError(f"duplicate stage names: {sorted(duplicates)}")
    return {"stages": {s.name: s.to_dvc() for s in stages()}}
