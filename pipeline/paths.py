"""Where every artifact of the pipeline lives (relative to the repository root)."""

from __future__ import annotations

from pathlib import PurePosixPath as P

ARTIFACTS = P("artifacts")
DATA = ARTIFACTS / "data"

#: Unlabeled 2D of the training clips (the self-supervised input).
TRAIN_2D = DATA / "train_2d.zarr"
#: The unlabeled clips' 3D ground truth and cameras: read by evaluation stages only.
TRAIN_3D_HIDDEN = DATA / "train_3d_hidden.zarr"
#: Test clips: 2D input and 3D ground truth.
TEST = DATA / "test.zarr"


def round_dir(k: int) -> P:
    """Folder of dual-loop round ``k``'s artifacts."""
    if k < 0:
        raise ValueError(f"round must be >= 0, got {k}")
    return ARTIFACTS / f"round_{k}"


# --- per-round artifacts -----------------------------------------------------------------

def bootstrap() -> P:
    """Round 0's procedural reference motion (no data: :mod:`posetriplet.imitator.bootstrap`)."""
    return round_dir(0) / "reference.zarr"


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


def hallucinated(k: int) -> P:
    """Motion the hallucinator generated from round ``k``'s imitated motion."""
    return round_dir(k) / "hallucinated.zarr"


def hallucinator(k: int) -> P:
    return round_dir(k) / "hallucinator.pt"


def hallucinate_metrics(k: int) -> P:
    return round_dir(k) / "hallucinate.json"


def reimitated(k: int) -> P:
    """Hallucinated motion re-imitated (sequences with zero terminations only)."""
    return round_dir(k) / "reimitated.zarr"


def reimitate_metrics(k: int) -> P:
    return round_dir(k) / "reimitate.json"


def reimitate_policy(k: int) -> P:
    return round_dir(k) / "reimitate_policy.pt"


def hallucinated_pairs(k: int) -> P:
    """2D-3D pairs projected from round ``k``'s re-imitated hallucinated motion."""
    return round_dir(k) / "pairs_hallucinated.zarr"


def project_hallucinated_info(k: int) -> P:
    return round_dir(k) / "project_hallucinated.json"


def ablation_estimator(k: int) -> P:
    """Round ``k``'s estimator trained without the hallucinated pairs (the ablation row)."""
    return round_dir(k) / "estimator_without_hallucination.pt"


def ablation_train_metrics(k: int) -> P:
    return round_dir(k) / "train_without_hallucination.json"


def ablation_test_estimate(k: int) -> P:
    return round_dir(k) / "test_estimate_without_hallucination.zarr"


def ablation_evaluation(k: int) -> P:
    return round_dir(k) / "eval_without_hallucination.json"


def diagnosis(k: int) -> P:
    """Round ``k``'s generated data scored against the hidden 3D (evaluation only)."""
    return round_dir(k) / "diagnosis.json"


ORACLE = ARTIFACTS / "oracle"
ORACLE_MODEL = ORACLE / "estimator.pt"
ORACLE_ESTIMATE = ORACLE / "test_estimate.zarr"
ORACLE_EVALUATION = ORACLE / "eval.json"

REPORT = ARTIFACTS / "report"
ROUNDS_TABLE = REPORT / "rounds.json"
ROUNDS_PLOT = REPORT / "rounds.csv"
ROUNDS_GIF = REPORT / "test_walk.gif"
ROUNDS_FIGURE = REPORT / "rounds.png"
