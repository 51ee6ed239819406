"""PlaceNet: architecture, loss, weights file (round trip and corrupt files), training."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
import torch

from placing_bt import estimation
from placing_bt.estimation import EstimatorError, make_estimator
from placing_bt.estimation.classical import render_band
from placing_bt.estimation.dataset import Dataset, read_dataset, write_dataset
from placing_bt.estimation.placenet import (
    MODALITIES,
    PLACENET_FORMAT,
    PlaceNet,
    PlaceNetEstimator,
    load_placenet,
    parameter_count,
    placing_normal_loss,
    save_placenet,
)
from placing_bt.estimation.rotations import (
    R_gripper_placing_from_in_hand_angle,
    Ry,
    axis_angle_to_matrix,
    is_rotation,
)
from placing_bt.estimation.train import evaluate_estimator, train_placenet

R_WG = Ry(np.pi / 2)


def synthetic_dataset(n: int, *, seed: int = 0) -> Dataset:
    """Stripes at random in-hand angles (image angle = -theta) with matching ground truth and a
    wrench that also carries the angle (so every modality has something to learn)."""
    rng = np.random.default_rng(seed)
    theta = rng.uniform(-60.0, 60.0, size=n)
    tactile = np.stack([render_band(angle_rad=-np.deg2rad(t), width=4, peak=0.4, noise_sd=0.01,
                                    rng=rng) for t in theta]).astype(np.float32)
    wrench = np.zeros((n, 6), np.float32)
    wrench[:, 0] = 2.0 * np.cos(np.deg2rad(theta))
    wrench[:, 2] = 2.0 * np.sin(np.deg2rad(theta))
    wrench += rng.normal(0.0, 0.05, size=wrench.shape).astype(np.float32)
    samples = {
        "tactile": tactile,
        "raw": np.round((1.0 - tactile) * 4095).astype(np.uint16),
        "wrench": wrench,
        "R_world_gripper": np.repeat(R_WG[None], n, axis=0).astype(np.float32),
        "R_gripper_placing": np.stack([R_gripper_placing_from_in_hand_angle(np.deg2rad(t))
                                       for t in theta]).astype(np.float32),
        "object": np.array(["cylinder"] * n),
        "in_hand_deg": theta.astype(np.float32),
        "arm_pose": np.zeros(n, np.int32),
        "seed": np.arange(n, dtype=np.int64),
    }
    return Dataset(samples=samples, meta={"seed": seed, "created_by": "test"}, path=None)


@pytest.fixture(scope="module")
def weights_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    torch.manual_seed(0)
    model = PlaceNet(modality="tactile")
    return save_placenet(tmp_path_factory.mktemp("w") / "placenet-tactile.pt", model,
                         card={"note": "untrained"})


def test_parameter_counts() -> None:
    counts = {m: parameter_count(PlaceNet(modality=m)) for m in MODALITIES}
    assert counts == {"tactile": 59222, "tactile-ft": 59990, "ft": 18182}
    assert all(50_000 <= counts[m] <= 600_000 for m in ("tactile", "tactile-ft"))


@pytest.mark.parametrize("modality", MODALITIES)
def test_forward_gives_rotations(modality: str) -> None:
    torch.manual_seed(1)
    model = PlaceNet(modality=modality).eval()
    R = model(torch.rand(5, 2, 16, 16), torch.randn(5, 6))
    assert R.shape == (5, 3, 3)
    assert all(is_rotation(r) for r in R.detach().numpy())


def test_modalities_ignore_unused_inputs() -> None:
    torch.manual_seed(2)
    tactile, wrench = torch.rand(3, 2, 16, 16), torch.randn(3, 6)
    t_only, ft_only = PlaceNet(modality="tactile").eval(), PlaceNet(modality="ft").eval()
    torch.testing.assert_close(t_only(tactile, wrench), t_only(tactile, 5 * wrench))
    torch.testing.assert_close(ft_only(tactile, wrench), ft_only(0 * tactile, wrench))


def _random_rotations(n: int, seed: int) -> torch.Tensor:
    rng = np.random.default_rng(seed)
    return torch.from_numpy(np.stack([axis_angle_to_matrix(rng.normal(size=3),
                                                           rng.uniform(0, np.pi))
                                      for _ in range(n)]))


def test_loss_ignores_rotation_about_the_placing_normal() -> None:
    R_true = _random_rotations(16, seed=0)
    base = placing_normal_loss(R_true, R_true)
    assert float(base) < 2e-3  # acos(1 - eps)
    for alpha in (0.3, 1.5, 3.0):
        Rz = torch.from_numpy(axis_angle_to_matrix(np.array([0, 0, 1.0]), alpha))
        torch.testing.assert_close(placing_normal_loss(R_true @ Rz, R_true), base)


def test_loss_equals_the_normal_angle() -> None:
    R_true = _random_rotations(16, seed=1)
    for beta in (0.05, 0.5, 1.0, 2.5):
        Rx = torch.from_numpy(axis_angle_to_matrix(np.array([1.0, 0, 0]), beta))
        # tilting the placing frame about its own x tilts the normal by exactly beta
        assert float(placing_normal_loss(R_true @ Rx, R_true)) == pytest.approx(beta, abs=1e-9)


def test_loss_gradient_is_finite_at_perfect_alignment() -> None:
    x = torch.tensor([[1.0, 0, 0, 0, 1.0, 0]], requires_grad=True)
    from placing_bt.estimation.rotations import rot6d_to_matrix

    R = rot6d_to_matrix(x)
    placing_normal_loss(R, R.detach()).backward()
    assert torch.all(torch.isfinite(x.grad))


def test_weights_round_trip(weights_file: Path) -> None:
    est = load_placenet(weights_file)
    assert isinstance(est, PlaceNetEstimator) and est.name == "placenet-tactile"
    assert est.card == {"note": "untrained"}
    again = make_estimator("placenet-tactile", weights=weights_file)
    frame = render_band(angle_rad=0.3, width=4, noise_sd=0.01)
    a, b = est.estimate(frame, np.zeros(6), R_WG), again.estimate(frame, np.zeros(6), R_WG)
    assert a.valid and b.valid
    np.testing.assert_array_equal(a.R_gripper_placing, b.R_gripper_placing)
    # the batch-1 fast path equals the network's own forward (torch Gram-Schmidt)
    with torch.no_grad():
        R_model = est.model(torch.from_numpy(frame[None].astype(np.float32)),
                            torch.zeros(1, 6))[0].numpy()
    np.testing.assert_allclose(a.R_gripper_placing, R_model, atol=1e-6)
    assert set(a.overlay) == {"in_hand_rad", "normal_gripper"}


def test_wrench_scale_round_trips(tmp_path: Path) -> None:
    model = PlaceNet(modality="ft")
    model.set_wrench_scale([1.0, 2.0, 3.0, 0.1, 0.2, 0.3])
    est = load_placenet(save_placenet(tmp_path / "ft.pt", model, card={}))
    np.testing.assert_allclose(est.model.wrench_scale.numpy(), [1, 2, 3, 0.1, 0.2, 0.3],
                               rtol=1e-6)


class Arbitrary:
    """Not something a weights file may contain."""

    def __init__(self) -> None:
        self.x = 1


def _payload(**changes: object) -> dict:
    model = PlaceNet(modality="tactile")
    payload = {"format": PLACENET_FORMAT.tag, "version": 1, "modality": "tactile",
               "state_dict": model.state_dict(), "wrench_scale": [1.0] * 6, "card": {}}
    payload.update(changes)
    return payload


def _corrupt_files(tmp_path: Path, weights_file: Path) -> dict[str, tuple[Path, str]]:
    good = weights_file.read_bytes()
    files: dict[str, tuple[bytes | dict, str]] = {
        "truncated": (good[: len(good) // 2], "cannot be read"),
        "random": (np.random.default_rng(0).bytes(4000), "cannot be read"),
        "pickle": (pickle.dumps(Arbitrary()), "cannot be read"),
        "empty": (b"", "cannot be read"),
        "tag": (_payload(format="someone.else"), "format tag is 'someone.else'"),
        "version": (_payload(version=3), "version 3 is not supported"),
        "modality": (_payload(modality="vision"), "modality 'vision' is not one of"),
        "state": (_payload(state_dict=PlaceNet(modality="ft").state_dict()),
                  "state_dict does not match"),
        "nan": (_payload(state_dict={k: v * np.nan for k, v in
                                     PlaceNet(modality="tactile").state_dict().items()}),
                "NaN/inf weights"),
        "scale": (_payload(wrench_scale=[0.0] * 6), "bad 'wrench_scale'"),
        "list": ([1, 2, 3], "top level is a list"),
    }
    out = {}
    for name, (content, message) in files.items():
        path = tmp_path / f"{name}.pt"
        if isinstance(content, bytes):
            path.write_bytes(content)
        else:
            torch.save(content, path)
        out[name] = (path, message)
    return out


def test_corrupt_weights_raise_estimator_error_naming_the_path(tmp_path: Path,
                                                               weights_file: Path) -> None:
    for name, (path, message) in _corrupt_files(tmp_path, weights_file).items():
        with pytest.raises(EstimatorError) as info:
            load_placenet(path)
        assert str(path) in str(info.value), name
        assert message in str(info.value), (name, str(info.value))


def test_wrong_modality_for_method(weights_file: Path) -> None:
    with pytest.raises(EstimatorError) as info:
        make_estimator("placenet-ft", weights=weights_file)
    assert str(weights_file) in str(info.value)
    assert "hold a 'tactile' network but method 'placenet-ft'" in str(info.value)


def test_missing_weights_say_how_to_train(tmp_path: Path, monkeypatch: pytest.MonkeyPatch
                                          ) -> None:
    monkeypatch.setattr(estimation, "MODELS_DIR", tmp_path / "models")
    expected = tmp_path / "models" / "placenet-tactile-ft.pt"
    assert estimation.default_weights("placenet-tactile-ft") == expected
    with pytest.raises(EstimatorError) as info:
        make_estimator("placenet-tactile-ft")
    assert str(expected) in str(info.value) and "placing-bt train" in str(info.value)
    with pytest.raises(EstimatorError, match="is a directory"):
        load_placenet(tmp_path)
    with pytest.raises(EstimatorError, match="has no weights"):
        estimation.default_weights("pca")


def test_bad_input_is_invalid(weights_file: Path) -> None:
    est = load_placenet(weights_file)
    frame = render_band(angle_rad=0.3, width=4)
    frame[0, 0, 0] = np.nan
    bad = est.estimate(frame, np.zeros(6), R_WG)
    assert not bad.valid and "tactile has 1 NaN" in bad.reason
    bad = est.estimate(frame[:1], np.zeros(6), R_WG)
    assert not bad.valid and "shape" in bad.reason
    ft = PlaceNetEstimator(PlaceNet(modality="ft"))
    bad = ft.estimate(np.zeros((2, 16, 16)), np.full(6, np.nan), R_WG)
    assert not bad.valid and "wrench has 6 NaN" in bad.reason


def test_training_lowers_the_loss_and_writes_a_card(tmp_path: Path) -> None:
    ds_dir = write_dataset(tmp_path / "data", synthetic_dataset(240).samples,
                           {"seed": 0, "created_by": "test"})
    out = tmp_path / "models" / "placenet-tactile.pt"
    result = train_placenet(read_dataset(ds_dir), "tactile", epochs=6, seed=0, out_path=out,
                            progress=False)
    assert result.n_train == 192 and result.n_test == 48
    assert result.best_test_loss_rad < 0.7 * result.test_loss_rad[0]
    assert result.train_loss_rad[-1] < result.train_loss_rad[0]
    assert result.best_test_loss_rad == min(result.test_loss_rad)
    loaded = load_placenet(out, expected_modality="tactile")
    card = loaded.card
    assert card["data_dir"] == str(ds_dir) and card["objects"] == ["cylinder"]
    assert card["n_samples"] == 240 and card["seed"] == 0 and card["epochs"] == 6
    assert card["best_epoch"] == result.best_epoch and card["parameter_count"] == 59222
    assert "stride 2" in card["architecture"]
    assert card["size_scale"] == 1.0
    text = out.with_suffix(".md").read_text()
    assert "Model card" in text and "- object sizes: as catalogued" in text
    assert "- object mass, friction, centre of mass: as catalogued" in text
    # the saved weights are the best checkpoint: held-out error matches the reported loss
    test_errors = evaluate_estimator(loaded, read_dataset(ds_dir))
    assert test_errors.shape == (240,) and np.all(np.isfinite(test_errors))
    np.testing.assert_allclose(
        evaluate_estimator(result.estimator, ds_dir), test_errors, atol=1e-6)


def test_training_is_deterministic() -> None:
    data = synthetic_dataset(60, seed=3)
    a = train_placenet(data, "tactile-ft", epochs=2, seed=4, progress=False)
    b = train_placenet(data, "tactile-ft", epochs=2, seed=4, progress=False)
    assert a.test_loss_rad == b.test_loss_rad and a.train_loss_rad == b.train_loss_rad
    c = train_placenet(data, "tactile-ft", epochs=2, seed=5, progress=False)
    assert c.test_loss_rad != a.test_loss_rad


def test_ft_only_trains(tmp_path: Path) -> None:
    result = train_placenet(synthetic_dataset(120, seed=1), "ft", epochs=4, seed=0,
                            progress=False)
    assert result.best_test_loss_rad < result.test_loss_rad[0]
    assert result.out_path is None and result.parameter_count == 18182


def test_evaluate_marks_invalid_estimates_nan() -> None:
    data = synthetic_dataset(4)
    data.samples["tactile"][1] = 0.0  # no contact
    errors = evaluate_estimator(make_estimator("pca"), data)
    assert np.isnan(errors[1]) and np.all(errors[[0, 2, 3]] < np.deg2rad(3.0))


def test_a_weights_file_is_read_once_per_process_until_it_changes(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    """Campaign workers build an estimator every trial: the file is read once, not each time."""
    path = tmp_path / "placenet-tactile.pt"
    torch.manual_seed(1)
    save_placenet(path, PlaceNet(modality="tactile"), card={"note": "first"})
    reads: list[Path] = []
    real_load = torch.load

    def counting_load(file, *args, **kwargs):
        reads.append(Path(file))
        return real_load(file, *args, **kwargs)

    monkeypatch.setattr(torch, "load", counting_load)
    first = load_placenet(path)
    again = load_placenet(path)
    assert len(reads) == 1 and again.card == {"note": "first"}
    frame = render_band(angle_rad=0.3, width=4, noise_sd=0.01)
    before = first.estimate(frame, np.zeros(6), R_WG).R_gripper_placing
    torch.manual_seed(2)
    save_placenet(path, PlaceNet(modality="tactile"), card={"note": "retrained"})
    retrained = load_placenet(path)
    assert len(reads) == 2 and retrained.card == {"note": "retrained"}
    after = retrained.estimate(frame, np.zeros(6), R_WG).R_gripper_placing
    assert not np.allclose(before, after)  # the new weights, not the cached ones


def test_the_card_says_when_the_objects_sizes_were_varied(tmp_path: Path) -> None:
    ds_dir = write_dataset(tmp_path / "data", synthetic_dataset(60).samples,
                           {"seed": 0, "created_by": "test", "size_scale": 2.5})
    out = tmp_path / "placenet-tactile.pt"
    result = train_placenet(read_dataset(ds_dir), "tactile", epochs=1, seed=0, out_path=out,
                            progress=False)
    assert result.card["size_scale"] == 2.5
    assert "log-uniform factor in [1/2.5, 2.5]" in out.with_suffix(".md").read_text()


def test_the_card_says_when_the_objects_dynamics_were_varied(tmp_path: Path) -> None:
    ds_dir = write_dataset(tmp_path / "data", synthetic_dataset(60).samples,
                           {"seed": 0, "created_by": "test", "mass_scale": 2.0,
                            "friction_scale": 1.25})
    out = tmp_path / "placenet-tactile.pt"
    result = train_placenet(read_dataset(ds_dir), "tactile", epochs=1, seed=0, out_path=out,
                            progress=False)
    assert result.card["dynamics"] == "mass 2.0; friction 1.25"
    assert "- object mass, friction, centre of mass: mass 2.0; friction 1.25" in \
        out.with_suffix(".md").read_text()
