"""Where every artifact of the pipeline lives (relative to the repository root)."""

from __future__ import annotations

from pathlib import PurePosixPath as P

ARTIFACTS = P("artifacts")
DATA = ARTIFACTS / "data"

#: Unlabeled 2D of the training clips (the self-supervised input).
TRAIN_2D = DATA / "train_2d.zarr"
#: Test clips: 2D input and 3D ground truth.
TEST = DATA / "test.zarr"


def round_dir(k: int) -> P:
    """Folder of dual-loop round ``k``'s artifacts."""
    if k < 0:
        raise ValueError(f"round must be >= 0, got {k}")
    return ARTIFACTS / f"round_{k}"


# --- per-round artifacts -----------------------------------------------------------------

def imitated(k: int) -> P:
    """Simulated motion of round ``k`` (round 0: random root paths followed)."""
    return round_dir(k) / "imitated.zarr"


def policy(k: int) -> P:
    return round_dir(k) / "policy.pt"


def imitate_metrics(k: int) -> P:
    return round_dir(k) / "imitate.json"


def estimated(k: int) -> P:
    """The previous round's estimator run on the unlabeled training 2D (rounds >= 1)."""
    return round_dir(k) / "estimated.zarr"


def pairs(k: int) -> P:
    """2D-3D training pairs projected from round ``k``'s simulated motion."""
    return round_dir(k) / "pairs.zarr"


def project_info(k: int) -> P:
    return round_dir(k) / "project.json"


def estimator(k: int) -> P:
    return round_dir(k) / "estimator.pt"


def train_metrics(k: int) -> P:
    return round_dir(k) / "train.json"


def test_estimate(k: int) -> P:
    return round_dir(k) / "test_estimate.zarr"


def evaluation(k: int) -> P:
    return round_dir(k) / "eval.json"


REPORT = ARTIFACTS / "report"
ROUNDS_TABLE = REPORT / "rounds.json"
ROUNDS_PLOT = REPORT / "rounds.csv"
ROUNDS_GIF = REPORT / "test_walk.gif"
