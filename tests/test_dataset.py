"""Dataset format v1: write / read round trip, validation errors, merging."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from placing_bt.estimation.dataset import (
    FIELDS,
    META_FILE,
    SAMPLES_FILE,
    DatasetError,
    dataset_meta_for_write,
    merge_datasets,
    read_dataset,
    write_dataset,
)
from placing_bt.estimation.rotations import R_gripper_placing_from_in_hand_angle, Ry


def make_samples(n: int, *, seed: int = 0, objects: tuple[str, ...] = ("cylinder", "cuboid")
                 ) -> dict[str, np.ndarray]:
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-40.0, 40.0, size=n).astype(np.float32)
    raw = rng.integers(3000, 4096, size=(n, 2, 16, 16)).astype(np.uint16)
    return {
        "tactile": (1.0 - raw / 4095.0).astype(np.float32),
        "raw": raw,
        "wrench": rng.normal(size=(n, 6)).astype(np.float32),
        "R_world_gripper": np.repeat(Ry(np.pi / 2)[None], n, axis=0).astype(np.float32),
        "R_gripper_placing": np.stack([R_gripper_placing_from_in_hand_angle(np.deg2rad(t))
                                       for t in theta]).astype(np.float32),
        "object": np.array([objects[i % len(objects)] for i in range(n)]),
        "in_hand_deg": theta,
        "arm_pose": (np.arange(n) % 5).astype(np.int32),
        "seed": (seed * 1000 + np.arange(n)).astype(np.int64),
    }


META = {"seed": 7, "created_by": "tests/test_dataset.py"}


def test_round_trip(tmp_path: Path) -> None:
    samples = make_samples(12)
    write_dataset(tmp_path / "ds", samples, META)
    ds = read_dataset(tmp_path / "ds")
    assert len(ds) == 12 and ds.path == tmp_path / "ds"
    for name, spec in FIELDS.items():
        np.testing.assert_array_equal(ds[name], samples[name])
        if spec.dtype != "U":
            assert ds[name].dtype == np.dtype(spec.dtype)
    header = json.loads((tmp_path / "ds" / META_FILE).read_text())
    assert header["format"] == "placing_bt.dataset" and header["version"] == 1
    assert header["count"] == 12 and header["objects"] == ["cuboid", "cylinder"]
    assert header["seed"] == 7 and header["created_by"] == "tests/test_dataset.py"
    assert header["conventions"] == "docs/CONVENTIONS.md"
    assert header["fields"]["tactile"]["shape"] == ["N", 2, 16, 16]
    assert set(header["fields"]) == set(FIELDS)
    assert ds.objects == ["cuboid", "cylinder"]


def test_extra_meta_is_kept_and_reserved_keys_refused(tmp_path: Path) -> None:
    write_dataset(tmp_path / "a", make_samples(3), {**META, "sim": {"dt": 0.005}})
    assert read_dataset(tmp_path / "a").meta["sim"] == {"dt": 0.005}
    with pytest.raises(DatasetError, match="may not set count"):
        write_dataset(tmp_path / "b", make_samples(3), {**META, "count": 3})
    with pytest.raises(DatasetError, match="needs 'created_by'"):
        write_dataset(tmp_path / "c", make_samples(3), {"seed": 1})


def test_refuses_to_overwrite(tmp_path: Path) -> None:
    write_dataset(tmp_path, make_samples(3), META)
    with pytest.raises(DatasetError, match="already exists"):
        write_dataset(tmp_path, make_samples(4), META)
    write_dataset(tmp_path, make_samples(4), META, overwrite=True)
    assert len(read_dataset(tmp_path)) == 4


@pytest.mark.parametrize(("change", "message"), [
    (lambda s: s.pop("wrench"), "missing field(s) wrench"),
    (lambda s: s.update(tactile=s["tactile"][:, 0]), "field 'tactile' has shape (5, 16, 16)"),
    (lambda s: s.update(wrench=s["wrench"].astype(np.float64)), "'wrench' has dtype float64"),
    (lambda s: s.update(arm_pose=s["arm_pose"][:4]), "field 'arm_pose' has shape (4,)"),
    (lambda s: s.update(extra=np.zeros(5)), "unknown field(s) extra"),
    (lambda s: s["tactile"].__setitem__((2, 0, 0, 0), np.nan),
     "1 NaN/inf values (first in sample 2)"),
    (lambda s: s.update(tactile=s["tactile"] * 4095), "expected normalised pressure"),
    (lambda s: s["R_gripper_placing"].__setitem__(3, np.eye(3) * 2),
     "sample 3 is not a rotation"),
    (lambda s: s.update(object=np.arange(5)), "'object' has dtype int64"),
])
def test_write_validates(tmp_path: Path, change: object, message: str) -> None:
    samples = make_samples(5)
    change(samples)  # type: ignore[operator]
    with pytest.raises(DatasetError) as info:
        write_dataset(tmp_path, samples, META)
    assert message in str(info.value)
    assert not (tmp_path / META_FILE).exists()


def _write_npz(path: Path, samples: dict[str, np.ndarray]) -> None:
    with path.open("wb") as f:
        np.savez(f, **samples)


def test_read_names_file_and_field(tmp_path: Path) -> None:
    write_dataset(tmp_path, make_samples(6), META)
    samples = make_samples(6)
    del samples["seed"]
    _write_npz(tmp_path / SAMPLES_FILE, samples)
    with pytest.raises(DatasetError, match=r"samples\.npz: missing field\(s\) seed"):
        read_dataset(tmp_path)
    samples = make_samples(6)
    samples["raw"] = samples["raw"][:, :, :8]
    _write_npz(tmp_path / SAMPLES_FILE, samples)
    with pytest.raises(DatasetError, match=r"samples\.npz: field 'raw' has shape"):
        read_dataset(tmp_path)
    _write_npz(tmp_path / SAMPLES_FILE, make_samples(5))  # count in dataset.json is 6
    with pytest.raises(DatasetError, match=r"expected \(6, 2, 16, 16\)"):
        read_dataset(tmp_path)


def _edit_header(directory: Path, **changes: object) -> None:
    path = directory / META_FILE
    header = json.loads(path.read_text())
    header.update(changes)
    path.write_text(json.dumps(header))


@pytest.mark.parametrize(("changes", "message"), [
    ({"version": 2}, "version 2 is not supported"),
    ({"format": "something.else"}, "format is 'something.else'"),
    ({"count": "six"}, "'count' must be a positive integer"),
    ({"objects": ["teapot"]}, "disagrees with the 'object' field"),
])
def test_read_validates_header(tmp_path: Path, changes: dict, message: str) -> None:
    write_dataset(tmp_path, make_samples(6), META)
    _edit_header(tmp_path, **changes)
    with pytest.raises(DatasetError) as info:
        read_dataset(tmp_path)
    assert message in str(info.value)
    assert str(tmp_path / META_FILE) in str(info.value)


def test_read_missing_and_corrupt_files(tmp_path: Path) -> None:
    with pytest.raises(DatasetError, match="dataset.json: not found"):
        read_dataset(tmp_path)
    write_dataset(tmp_path, make_samples(3), META)
    (tmp_path / META_FILE).write_text("{not json")
    with pytest.raises(DatasetError, match="not valid JSON"):
        read_dataset(tmp_path)
    write_dataset(tmp_path, make_samples(3), META, overwrite=True)
    (tmp_path / SAMPLES_FILE).write_bytes(b"garbage" * 10)
    with pytest.raises(DatasetError, match=r"samples\.npz: cannot be read"):
        read_dataset(tmp_path)


def test_read_refuses_pickled_arrays(tmp_path: Path) -> None:
    write_dataset(tmp_path, make_samples(3), META)
    samples = make_samples(3)
    samples["object"] = np.array(["a", "b", "c"], dtype=object)  # needs pickle to store
    _write_npz(tmp_path / SAMPLES_FILE, samples)
    with pytest.raises(DatasetError, match="without pickles"):
        read_dataset(tmp_path)


def test_merge(tmp_path: Path) -> None:
    write_dataset(tmp_path / "a", make_samples(4, seed=1, objects=("cylinder",)), META)
    write_dataset(tmp_path / "b", make_samples(3, seed=2, objects=("cuboid",)),
                  {"seed": 8, "created_by": "other"})
    a, b = read_dataset(tmp_path / "a"), read_dataset(tmp_path / "b")
    merged = merge_datasets([a, b])
    assert len(merged) == 7 and merged.objects == ["cuboid", "cylinder"]
    np.testing.assert_array_equal(merged["seed"], np.concatenate([a["seed"], b["seed"]]))
    assert [s["seed"] for s in merged.meta["sources"]] == [7, 8]
    write_dataset(tmp_path / "m", merged.samples, dataset_meta_for_write(merged))
    again = read_dataset(tmp_path / "m")
    assert len(again) == 7 and again.meta["sources"][0]["path"] == str(tmp_path / "a")
    with pytest.raises(DatasetError):
        merge_datasets([])


def test_a_merge_keeps_the_settings_its_parts_share(tmp_path: Path) -> None:
    """Shards of one collection merge into a dataset that still names its sensor profile
    (a model trained on it must not be labelled with another profile)."""
    settings = {"created_by": "x", "sensor": "realistic", "angle_range_deg": 60.0}
    write_dataset(tmp_path / "a", make_samples(2, seed=1), {**settings, "seed": 1, "shard": 0})
    write_dataset(tmp_path / "b", make_samples(2, seed=2), {**settings, "seed": 1, "shard": 1})
    write_dataset(tmp_path / "c", make_samples(2, seed=3),
                  {**settings, "seed": 1, "sensor": "ideal", "angle_range_deg": 30.0})
    a, b, c = (read_dataset(tmp_path / name) for name in "abc")
    same = merge_datasets([a, b]).meta
    assert same["sensor"] == "realistic" and same["angle_range_deg"] == 60.0
    assert "shard" not in same and same["seed"] is None
    mixed = merge_datasets([a, c]).meta
    assert mixed["sensor"] == "mixed: ideal, realistic" and "angle_range_deg" not in mixed
    assert merge_datasets([read_dataset(tmp_path / "a")]).meta["sensor"] == "realistic"


def test_subset() -> None:
    from placing_bt.estimation.dataset import Dataset

    ds = Dataset(samples=make_samples(6), meta={"count": 6}, path=None)
    sub = ds.subset([0, 2])
    assert len(sub) == 2 and sub.meta["count"] == 2 and sub.objects == ["cylinder"]


def test_a_merge_of_catalogued_and_size_varied_parts_says_mixed(tmp_path: Path) -> None:
    """Data from before --size-scale existed counts as size_scale 1: a merge with varied data
    is "mixed", never labelled as one of its parts."""
    write_dataset(tmp_path / "old", make_samples(2, seed=1), {"created_by": "x", "seed": 1})
    write_dataset(tmp_path / "varied", make_samples(2, seed=2),
                  {"created_by": "x", "seed": 2, "size_scale": 2.5})
    write_dataset(tmp_path / "plain", make_samples(2, seed=3),
                  {"created_by": "x", "seed": 3, "size_scale": 1.0})
    old, varied, plain = (read_dataset(tmp_path / name) for name in ("old", "varied", "plain"))
    assert merge_datasets([old, varied]).meta["size_scale"] == "mixed: 1.0, 2.5"
    assert merge_datasets([varied, varied]).meta["size_scale"] == 2.5
    assert "size_scale" not in merge_datasets([old, plain]).meta  # both as catalogued


def test_a_merge_of_reference_and_fast_physics_parts_says_mixed(tmp_path: Path) -> None:
    """A dataset without a physics entry was collected on the reference physics."""
    write_dataset(tmp_path / "old", make_samples(2, seed=1), {"created_by": "x", "seed": 1})
    write_dataset(tmp_path / "fast", make_samples(2, seed=2),
                  {"created_by": "x", "seed": 2, "physics": "fast"})
    old, fast = read_dataset(tmp_path / "old"), read_dataset(tmp_path / "fast")
    assert merge_datasets([old, fast]).meta["physics"] == "mixed: fast, reference"
    assert merge_datasets([fast, fast]).meta["physics"] == "fast"
    assert "physics" not in merge_datasets([old, old]).meta


def test_a_merge_of_parts_with_and_without_mass_variation_says_mixed(tmp_path: Path) -> None:
    write_dataset(tmp_path / "old", make_samples(2, seed=1), {"created_by": "x", "seed": 1})
    write_dataset(tmp_path / "heavy", make_samples(2, seed=2),
                  {"created_by": "x", "seed": 2, "mass_scale": 2.0, "com_shift_m": 0.02})
    old, heavy = read_dataset(tmp_path / "old"), read_dataset(tmp_path / "heavy")
    meta = merge_datasets([old, heavy]).meta
    assert meta["mass_scale"] == "mixed: 1.0, 2.0"
    assert meta["com_shift_m"] == "mixed: 0.0, 0.02"
    assert "friction_scale" not in meta  # neither part varied it


@pytest.mark.parametrize(("header", "message"), [
    ({"format": "placing_bt.dataset", "version": 1},
     "format is 'placing_bt.dataset', expected 'placing_bt.shards'"),
    ({"format": "placing_bt.shards", "version": 7},
     r"version 7 is not supported \(this code reads version 1\)"),
])
def test_a_shards_manifest_of_another_format_or_version_is_refused(tmp_path: Path,
                                                                   header: dict,
                                                                   message: str) -> None:
    (tmp_path / "shards.json").write_text(json.dumps({**header, "shards": 1}))
    with pytest.raises(DatasetError, match=message):
        read_dataset(tmp_path)
