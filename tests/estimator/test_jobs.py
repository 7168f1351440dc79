"""Training jobs over pair stores: how several stores are balanced."""

import pytest

from posetriplet.errors import InputError
from posetriplet.estimator.config import TrainConfig
from posetriplet.estimator.jobs import _grouped_by_round
from posetriplet.formats.demo import load_demo_mocap
from posetriplet.store import read_store, write_store


def test_balancing_by_round_groups_a_rounds_imitated_and_hallucinated_pairs(tmp_path):
    demo = load_demo_mocap()
    written = {}
    # The round graph's order: every round's pairs, then the hallucinated ones; and a store without a round.
    for name, clip, round_ in [("r0", 0, 0), ("r1", 1, 1), ("r2", 2, 2), ("r2_hallucinated", 3, 2), ("other", 4, None)]:
        path = tmp_path / f"{name}.zarr"
        write_store(path, demo.select([clip]), provenance={"stage": "project", "round": round_})
        written[name] = path
    order = ["r0", "r1", "other", "r2", "r2_hallucinated"]
    paths = [written[n] for n in order]
    sets = [read_store(p) for p in paths]
    rounds = [(s.attrs.get("provenance") or {}).get("round") for s in sets]  # as train_files reads them
    assert rounds == [0, 1, None, 2, 2]
    grouped, groups = _grouped_by_round(rounds, sets)
    frames = {n: s.num_frames for n, s in zip(order, sets)}
    assert [s.names for s in grouped] == [sets[order.index(n)].names for n in ("r0", "r1", "r2", "r2_hallucinated",
                                                                              "other")]
    assert groups == [frames["r0"], frames["r1"], frames["r2"] + frames["r2_hallucinated"], frames["other"]]
    with pytest.raises(InputError, match="balance_by"):
        TrainConfig(balance_by="frames")
