"""A tiny estimator run with every training term, for tests/estimator/test_distributed.py.

``python ddp_tiny_run.py OUT`` trains in one process; ``torchrun --nproc_per_node=2
ddp_tiny_run.py OUT`` trains the same global batch data-parallel. Each rank writes
``OUT/rank<r>.pt`` (its final weights and the logged losses) and rank 0 ``OUT/p1.txt``
(P1 in mm of the final model on held-out windows).
"""

import sys
from pathlib import Path

import torch

from posetriplet.camera import CameraSampler, CameraSamplerConfig
from posetriplet.estimator.config import EstimatorConfig, TrainConfig
from posetriplet.estimator.data import UnlabeledWindowSampler
from posetriplet.estimator.distributed import ranks_from_environment
from posetriplet.estimator.train import build_model, train
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.projector.heuristic import ProjectedWindowSampler
from posetriplet.views import view_motion


def main(out: Path, steps: int = 40) -> None:
    motion = load_demo_mocap()
    walk = motion.select([motion.index("walk"), motion.index("walker_turn_left1")])
    real = view_motion(motion.select([motion.index("run")]), CameraSampler(CameraSamplerConfig(), seed=5),
                       keep_3d=False)
    est = EstimatorConfig(filter_widths=(3, 3), channels=32, dropout=0.1)
    cfg = TrainConfig(steps=steps, batch_size=64, unlabeled_batch_size=32, lr=3e-3, seed=0, decay_every=10,
                      num_threads=1, novel_view_weight=0.1)
    model = build_model(est, ProjectedWindowSampler.from_motion(walk, 9, seed=[0, 1]), 0, device="cpu")
    result = train(model, ProjectedWindowSampler.from_motion(walk, 9, seed=[0, 2]), cfg, progress=False,
                   log_every=10, unlabeled=UnlabeledWindowSampler.from_motion(real, 9, seed=[0, 4]))
    ranks = ranks_from_environment()
    out.mkdir(parents=True, exist_ok=True)
    torch.save({"state": result.model.state_dict(), "losses": [h["loss"] for h in result.history]},
               out / f"rank{ranks.rank}.pt")
    if ranks.is_main:
        slopes, points = ProjectedWindowSampler.from_motion(walk, 9, seed=[0, 9]).sample(512)
        with torch.no_grad():
            pose, _ = result.model.eval().forward_window(torch.from_numpy(slopes))
        target = torch.from_numpy(points) - torch.from_numpy(points)[:, :1]
        p1 = float(torch.linalg.norm(pose - target, dim=-1).mean()) * 1000
        (out / "p1.txt").write_text(f"{p1:.4f}\n")


if __name__ == "__main__":
    main(Path(sys.argv[1]))
