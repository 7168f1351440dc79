"""The Zarr motion store: round trip, validation, corruption detection, file count, atomicity."""

import json

import numpy as np
import pytest
import zarr

import posetriplet.store as store_module
from posetriplet.errors import InputError
from posetriplet.store import (MotionSet, atomic_path, make_provenance, read_attrs, read_store, summarize,
                               write_store)


def motion_set(lengths=(5, 3, 7), seed=0):
    rng = np.random.default_rng(seed)
    seqs = [{"joints_3d": rng.normal(size=(T, 17, 3)).astype(np.float32),
             "joints_2d": rng.uniform(0, 1000, size=(T, 17, 2)).astype(np.float32),
             "confidence": rng.uniform(size=(T, 17)).astype(np.float32),
             "qpos": rng.normal(size=(T, 35)),
             "contact": rng.integers(0, 2, size=(T, 2)).astype(np.int8)} for T in lengths]
    n = len(lengths)
    per_seq = {"fps": np.full(n, 30.0), "camera_intrinsics": rng.uniform(500, 1500, (n, 4)),
               "camera_image_size": np.tile([1000.0, 1000.0], (n, 1)),
               "camera_rotation": np.tile(np.eye(3), (n, 1, 1)), "camera_translation": rng.normal(size=(n, 3)),
               "terminations": np.arange(n), "difficulty": rng.uniform(size=n)}
    names = [f"clip{i}/view0" for i in range(n)]
    return MotionSet.from_sequences(names, seqs, per_sequence=per_seq, sources=[f"clip{i}" for i in range(n)],
                                    fps=30.0, attrs={"note": "test"})


def test_round_trip_keeps_everything(tmp_path):
    motion = motion_set()
    provenance = make_provenance("test", {"a": 1}, {"x": tmp_path})
    write_store(tmp_path / "m.zarr", motion, provenance)
    back = read_store(tmp_path / "m.zarr")
    assert back.names == motion.names and back.sources == motion.sources
    assert back.lengths.tolist() == [5, 3, 7] and back.fps == 30.0
    for k, v in motion.frames.items():
        np.testing.assert_array_equal(back.frames[k], v)
        assert back.frames[k].dtype == store_module.FRAME_FIELDS.get(k, (None, v.dtype))[1]
    for k, v in motion.sequences.items():
        np.testing.assert_array_equal(back.sequences[k], v)
    assert back.attrs["note"] == "test"
    assert back.attrs["provenance"]["stage"] == "test"
    assert back.attrs["provenance"]["config_hash"] == provenance["config_hash"]
    assert back.attrs["provenance"]["code_version"]
    np.testing.assert_array_equal(back.sequence("clip1/view0")["joints_3d"], motion.split("joints_3d")[1])
    assert back.cameras()[2].translation.tolist() == motion.sequences["camera_translation"][2].tolist()


def test_read_selected_fields(tmp_path):
    write_store(tmp_path / "m.zarr", motion_set())
    back = read_store(tmp_path / "m.zarr", fields=["joints_2d"])
    assert list(back.frames) == ["joints_2d"]
    with pytest.raises(InputError, match="no frame field.s. nope"):
        read_store(tmp_path / "m.zarr", fields=["nope"])


def test_select_concatenate_split():
    motion = motion_set()
    sub = motion.select([2, 0])
    assert sub.names == ["clip2/view0", "clip0/view0"] and sub.lengths.tolist() == [7, 5]
    np.testing.assert_array_equal(sub.split("qpos")[1], motion.split("qpos")[0])
    other = motion_set(seed=1).select([0])
    other.names = ["extra"]
    both = MotionSet.concatenate([motion, other])
    assert len(both) == 4 and both.num_frames == 20
    np.testing.assert_array_equal(both.sequence("extra")["qpos"], other.frames["qpos"])
    with pytest.raises(InputError, match="duplicate sequence names"):
        MotionSet.concatenate([motion, motion])


@pytest.mark.parametrize("change, message", [
    (lambda m: m.frames.__setitem__("joints_3d", m.frames["joints_3d"][:-1]), "has 14 rows, expected 15"),
    (lambda m: m.frames.__setitem__("joints_2d", np.zeros((15, 16, 2))), r"shape \(15, 16, 2\)"),
    (lambda m: m.frames["joints_3d"].__setitem__((0, 0, 0), np.nan), "NaN or inf"),
    (lambda m: m.sequences.__setitem__("fps", np.ones(2)), "has 2 rows, expected 3"),
    (lambda m: setattr(m, "names", ["a", "a", "b"]), "duplicate sequence names: a"),
])
def test_validation(change, message):
    motion = motion_set()
    change(motion)
    with pytest.raises(InputError, match=message):
        motion.validate()


def test_zero_length_sequence_is_refused():
    with pytest.raises(InputError, match="zero-length sequence.s.: b"):
        MotionSet(["a", "b"], [3, 0], {"joints_3d": np.zeros((3, 17, 3), np.float32)})


def test_corrupted_values_fail_the_checksum(tmp_path):
    path = tmp_path / "m.zarr"
    write_store(path, motion_set())
    arr = zarr.open_array(str(path / "frames" / "joints_3d"), mode="r+")
    arr[0, 0, 0] = 123.0  # a valid chunk with different content
    with pytest.raises(InputError, match="'frames/joints_3d' is truncated or corrupt .checksum mismatch."):
        read_store(path)


def test_missing_chunk_or_array_is_detected(tmp_path):
    path = tmp_path / "m.zarr"
    write_store(path, motion_set())
    chunk = next(p for p in (path / "frames" / "qpos").rglob("*") if p.is_file() and p.name != "zarr.json")
    chunk.unlink()
    with pytest.raises(InputError, match="truncated or corrupt"):
        read_store(path)
    write_store(path, motion_set())
    (path / "offsets" / "zarr.json").unlink()
    with pytest.raises(InputError, match="'offsets' is missing or unreadable"):
        read_store(path)


def test_foreign_old_and_newer_stores(tmp_path):
    with pytest.raises(InputError, match="no such store"):
        read_store(tmp_path / "none.zarr")
    (tmp_path / "dir").mkdir()
    with pytest.raises(InputError, match="not a Zarr store"):
        read_store(tmp_path / "dir")
    zarr.open_group(str(tmp_path / "foreign.zarr"), mode="w")
    with pytest.raises(InputError, match="not a posetriplet motion store"):
        read_store(tmp_path / "foreign.zarr")
    path = tmp_path / "m.zarr"
    write_store(path, motion_set())
    group = zarr.open_group(str(path), mode="r+")
    group.attrs["schema_version"] = 99
    with pytest.raises(InputError, match="schema version 99 is newer"):
        read_attrs(path)
    group.attrs["schema_version"] = 1
    group.attrs["skeleton"] = "smpl24"
    with pytest.raises(InputError, match="skeleton 'smpl24'"):
        read_store(path)
    (path / "zarr.json").write_text("{ broken")
    with pytest.raises(InputError, match="unreadable Zarr metadata"):
        read_store(path)


def test_ten_thousand_sequences_are_few_files(tmp_path):
    rng = np.random.default_rng(0)
    n, lengths = 10_000, rng.integers(5, 15, size=10_000)
    f = int(lengths.sum())
    motion = MotionSet(
        names=[f"s{i}" for i in range(n)], lengths=lengths,
        frames={"joints_3d": rng.normal(size=(f, 17, 3)).astype(np.float32),
                "joints_2d": rng.normal(size=(f, 17, 2)).astype(np.float32),
                "confidence": np.ones((f, 17), np.float32)},
        sequences={"fps": np.full(n, 30.0), "camera_intrinsics": np.ones((n, 4)),
                   "camera_image_size": np.ones((n, 2)), "camera_rotation": np.tile(np.eye(3), (n, 1, 1)),
                   "camera_translation": np.zeros((n, 3)), "terminations": np.zeros(n, np.int64)},
        fps=30.0)
    path = write_store(tmp_path / "big.zarr", motion)
    files = [p for p in path.rglob("*") if p.is_file()]
    print(f"{len(files)} files for {n} sequences")
    assert len(files) <= 60, len(files)          # DVC hashes every file: keep it to a few dozen
    back = read_store(path)
    assert len(back) == n and back.lengths.tolist() == lengths.tolist()
    np.testing.assert_array_equal(back.sequence(n - 1)["joints_2d"], motion.split("joints_2d")[-1])


def test_overwrite_is_atomic(tmp_path, monkeypatch):
    path = tmp_path / "m.zarr"
    write_store(path, motion_set((4,)))
    real_crc = store_module._crc
    calls = []

    def failing(arr):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt  # like Ctrl-C in the middle of writing
        return real_crc(arr)

    monkeypatch.setattr(store_module, "_crc", failing)
    with pytest.raises(KeyboardInterrupt):
        write_store(path, motion_set((9, 9)))
    monkeypatch.setattr(store_module, "_crc", real_crc)
    assert read_store(path).lengths.tolist() == [4]        # the old store, intact
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.zarr"]
    write_store(path, motion_set((9, 9)))
    assert read_store(path).lengths.tolist() == [9, 9]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.zarr"]


def test_atomic_path_for_files(tmp_path):
    target = tmp_path / "out.json"
    target.write_text("old")
    with pytest.raises(ValueError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise ValueError("boom")
    assert target.read_text() == "old" and len(list(tmp_path.iterdir())) == 1
    with atomic_path(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new"


def test_summarize(tmp_path):
    write_store(tmp_path / "m.zarr", motion_set(), make_provenance("unit"))
    s = summarize(tmp_path / "m.zarr")
    assert s["sequences"] == 3 and s["frames"] == 15 and s["fps"] == 30.0
    assert s["seconds"] == pytest.approx(15 / 30)
    assert s["length_frames"] == {"min": 3, "median": 5.0, "max": 7}
    assert s["frame_arrays"]["joints_2d"]["shape"] == [15, 17, 2]
    assert s["provenance"]["stage"] == "unit"
    json.dumps(s)  # JSON-able
