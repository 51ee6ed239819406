"""Line-fitting baselines on synthetic tactile images in our conventions (CONVENTIONS.md)."""

from __future__ import annotations

import numpy as np
import pytest

from placing_bt.estimation import EstimatorError, make_estimator, placing_normal_world
from placing_bt.estimation.classical import (
    HoughEstimator,
    PCAEstimator,
    StripHoughEstimator,
    StructureTensorEstimator,
    merge_pads,
    render_band,
)
from placing_bt.estimation.interface import Estimate
from placing_bt.estimation.rotations import (
    Ry,
    in_hand_angle_from_R,
    is_rotation,
)

WRENCH = np.zeros(6)
R_WG = Ry(np.pi / 2)  # approach axis (gripper x) pointing down: R @ x = -z_world
LINE_ESTIMATORS = (PCAEstimator, StripHoughEstimator, StructureTensorEstimator)
ANGLES_DEG = np.arange(-60.0, 61.0, 5.0)


def in_hand_deg(est: Estimate) -> float:
    assert est.valid, est.reason
    return float(np.rad2deg(in_hand_angle_from_R(est.R_gripper_placing)))


def physical_stripe(theta: float, *, half_width_mm: float = 10.0, peak: float = 0.4
                    ) -> np.ndarray:
    """Both pads pressed by a long object whose axis (its placing normal) is at in-hand angle
    theta, computed from the taxel positions of CONVENTIONS.md, not from render_band."""
    r, c = np.mgrid[0:16, 0:16].astype(float)
    x = (r - 7.5) * 5.0
    z_left, z_right = (c - 7.5) * 5.0, -(c - 7.5) * 5.0
    # distance of (x, z) from the axis through the origin along z_p = (-cos t, sin t)
    pads = [np.abs(x * np.sin(theta) + z * np.cos(theta)) <= half_width_mm
            for z in (z_left, z_right)]
    return peak * np.stack(pads).astype(float)


def test_merge_pads_overlays_mirrored_right_pad() -> None:
    image = np.zeros((16, 16))
    image[3, 12] = 1.0  # row 3, column 12 of the left pad: gripper z = +22.5 mm
    right = np.zeros((16, 16))
    right[3, 3] = 1.0  # the same gripper point on the right pad: z = -(3 - 7.5) * 5 = +22.5 mm
    np.testing.assert_array_equal(merge_pads(np.stack((image, right))), image)
    frame = render_band(angle_rad=0.4, width=3)
    np.testing.assert_allclose(merge_pads(frame), frame[0])


@pytest.mark.parametrize("cls", LINE_ESTIMATORS)
def test_recovers_in_hand_angle_of_physical_stripe(cls: type) -> None:
    """End to end through the conventions: pad geometry -> image -> theta."""
    for theta_deg in (-50.0, -20.0, 0.0, 30.0, 55.0):
        frame = physical_stripe(np.deg2rad(theta_deg))
        assert in_hand_deg(cls().estimate(frame, WRENCH, R_WG)) == pytest.approx(theta_deg,
                                                                                 abs=3.0)


@pytest.mark.parametrize("cls", LINE_ESTIMATORS)
@pytest.mark.parametrize("seed", [0, 1])
def test_recovers_stripe_angle_with_noise(cls: type, seed: int) -> None:
    rng = np.random.default_rng(seed)
    estimator = cls()
    for theta_deg in ANGLES_DEG:
        frame = render_band(angle_rad=-np.deg2rad(theta_deg), width=4, peak=0.4,
                            noise_sd=0.01, rng=rng)
        est = estimator.estimate(frame, WRENCH, R_WG)
        assert abs(in_hand_deg(est) - theta_deg) < 3.0, (estimator, theta_deg)
        assert is_rotation(est.R_gripper_placing)
        assert est.reason == ""


def test_hough_line_angle_conversion_on_digital_lines() -> None:
    """A one-taxel line along the rows is phi = 0; along r = c it is phi = +45 deg (from the
    row axis towards +column), i.e. in-hand angle -45 deg. Checks phi = -psi for skimage."""
    along_rows = np.zeros((16, 16))
    along_rows[:, 5] = 0.5
    diagonal = np.eye(16) * 0.5
    anti_diagonal = np.fliplr(diagonal)
    for image, phi_deg in ((along_rows, 0.0), (diagonal, 45.0), (anti_diagonal, -45.0)):
        frame = np.stack((image, np.fliplr(image)))
        est = HoughEstimator().estimate(frame, WRENCH, R_WG)
        assert np.rad2deg(est.overlay["angle_rad"]) == pytest.approx(phi_deg, abs=1.0)
        assert in_hand_deg(est) == pytest.approx(-phi_deg, abs=1.0)


def test_plain_seed_hough_is_grid_biased_on_thick_bands() -> None:
    """Why hough-strip counts votes over a strip: the paper's plain method (``hough``, one
    1-taxel line, no tie averaging) snaps toward the grid's 45 degrees on a wide band."""
    frame = render_band(angle_rad=-np.deg2rad(30.0), width=6, peak=0.3)
    plain = make_estimator("hough").estimate(frame, WRENCH, R_WG)
    strip = make_estimator("hough-strip").estimate(frame, WRENCH, R_WG)
    assert isinstance(make_estimator("hough"), HoughEstimator)
    assert (make_estimator("hough").vote_window, make_estimator("hough").tie_votes) == (1, 0)
    assert abs(in_hand_deg(plain) - 30.0) > abs(in_hand_deg(strip) - 30.0)
    assert abs(in_hand_deg(strip) - 30.0) < 3.0


def test_pca_biased_on_wide_clipped_band_structure_tensor_is_not() -> None:
    """The cuboid case of docs/SIMULATION.md: a dim band 10 taxels wide, clipped by the pad."""
    rng = np.random.default_rng(5)
    pca_err, st_err = [], []
    for theta_deg in np.arange(-40.0, 41.0, 5.0):
        frame = render_band(angle_rad=-np.deg2rad(theta_deg), width=10, peak=0.14,
                            noise_sd=0.01, rng=rng)
        pca_err.append(in_hand_deg(PCAEstimator().estimate(frame, WRENCH, R_WG)) - theta_deg)
        st_err.append(in_hand_deg(StructureTensorEstimator().estimate(frame, WRENCH, R_WG))
                      - theta_deg)
    pca_err, st_err = np.abs(pca_err), np.abs(st_err)
    assert st_err.max() < 3.0
    assert pca_err.mean() > 2.0 * st_err.mean()
    assert pca_err.max() > 6.0
    # the bias points toward the 45-degree diagonal
    frame = render_band(angle_rad=-np.deg2rad(20.0), width=10, peak=0.14)
    assert in_hand_deg(PCAEstimator().estimate(frame, WRENCH, R_WG)) > 23.0


@pytest.mark.parametrize("cls", LINE_ESTIMATORS)
def test_no_contact_is_invalid_with_reason(cls: type) -> None:
    rng = np.random.default_rng(0)
    for frame in (np.zeros((2, 16, 16)), np.clip(rng.normal(0, 0.01, (2, 16, 16)), 0, 1)):
        est = cls().estimate(frame, WRENCH, R_WG)
        assert not est.valid
        assert "no contact on either pad" in est.reason
        assert np.all(np.isnan(est.R_gripper_placing))
        with pytest.raises(EstimatorError, match="invalid"):
            placing_normal_world(est, R_WG)


def test_round_blob_has_no_line() -> None:
    r, c = np.mgrid[0:16, 0:16]
    blob = 0.5 * np.exp(-((r - 7.5) ** 2 + (c - 7.5) ** 2) / 8.0)
    frame = np.stack((blob, np.fliplr(blob)))
    pca = PCAEstimator().estimate(frame, WRENCH, R_WG)
    st = StructureTensorEstimator().estimate(frame, WRENCH, R_WG)
    assert not pca.valid and "main axis" in pca.reason
    assert not st.valid and "no line found" in st.reason


def test_too_few_taxels_for_hough() -> None:
    frame = np.zeros((2, 16, 16))
    frame[0, 2:6, 4] = 0.5  # 4 taxels on one pad: 0.25 merged, < 7 votes
    est = HoughEstimator().estimate(frame, WRENCH, R_WG)
    assert not est.valid and "no line found" in est.reason


@pytest.mark.parametrize("cls", LINE_ESTIMATORS)
def test_bad_inputs_are_invalid_not_raised(cls: type) -> None:
    good = render_band(angle_rad=0.2, width=4)
    nan_frame = good.copy()
    nan_frame[1, 3, 4] = np.nan
    cases = {
        "tactile has 1 NaN": (nan_frame, WRENCH, R_WG),
        "tactile has shape (16, 16)": (good[0], WRENCH, R_WG),
        "wrench has 0 NaN and 1 inf": (good, np.array([0, 0, np.inf, 0, 0, 0]), R_WG),
        "wrench has shape (3,)": (good, np.zeros(3), R_WG),
        "expected normalised pressure": (good * 4095.0, WRENCH, R_WG),
        "R_world_gripper is not a rotation": (good, WRENCH, 2 * np.eye(3)),
    }
    for expected, args in cases.items():
        est = cls().estimate(*args)
        assert not est.valid
        assert expected in est.reason, est.reason


@pytest.mark.parametrize("cls", LINE_ESTIMATORS)
def test_overlay_has_line_angle_and_centre(cls: type) -> None:
    frame = render_band(angle_rad=np.deg2rad(25.0), width=4, centre_rc=(6.0, 9.0))
    est = cls().estimate(frame, WRENCH, R_WG)
    assert np.rad2deg(est.overlay["angle_rad"]) == pytest.approx(25.0, abs=3.0)
    r, c = est.overlay["centre_rc"]
    # the centre lies on the band's axis (the centroid of the clipped band slides along it)
    offset = -(r - 6.0) * np.sin(np.deg2rad(25.0)) + (c - 9.0) * np.cos(np.deg2rad(25.0))
    assert abs(offset) < 0.5


def test_placing_normal_world_points_up_for_upright_object() -> None:
    est = PCAEstimator().estimate(physical_stripe(0.0), WRENCH, R_WG)
    np.testing.assert_allclose(placing_normal_world(est, R_WG), [0, 0, 1], atol=1e-6)


def test_make_estimator_classical_and_errors() -> None:
    assert make_estimator("pca").name == "pca"
    assert make_estimator("hough").name == "hough"
    assert make_estimator("structure-tensor").name == "structure-tensor"
    with pytest.raises(EstimatorError, match="did you mean 'hough'"):
        make_estimator("hugh")
    with pytest.raises(EstimatorError, match="did you mean 'pca'"):
        make_estimator("PCA")
    with pytest.raises(EstimatorError, match="mocap"):
        make_estimator("oracle")
    with pytest.raises(EstimatorError, match="takes no weights"):
        make_estimator("pca", weights="models/x.pt")


def test_threshold_is_configurable() -> None:
    frame = render_band(angle_rad=0.3, width=4, peak=0.1)
    assert PCAEstimator(threshold=0.05).estimate(frame, WRENCH, R_WG).valid
    assert not PCAEstimator(threshold=0.2).estimate(frame, WRENCH, R_WG).valid
    with pytest.raises(ValueError):
        PCAEstimator(threshold=1.5)


def test_pca_follows_the_pressure_not_the_taxel_count() -> None:
    """The covariance is force-weighted: a firm thin band outweighs a faint wide one that
    crosses it (unweighted, the faint one's taxels would pull the axis ~50 degrees off)."""
    firm = render_band(angle_rad=-np.deg2rad(20.0), width=2, peak=0.8)
    faint = render_band(angle_rad=-np.deg2rad(-50.0), width=3, peak=0.07)
    frame = np.clip(firm + faint, 0.0, 1.0)
    assert np.count_nonzero(merge_pads(faint) > 0.05) > np.count_nonzero(merge_pads(firm) > 0.05)
    assert abs(in_hand_deg(PCAEstimator().estimate(frame, WRENCH, R_WG)) - 20.0) < 5.0


def test_structure_tensor_ignores_what_lies_below_the_threshold() -> None:
    """The image is soft-thresholded before differentiation: a striped pattern just under the
    noise threshold, away from the contact, changes nothing (it would add strong gradients)."""
    band = render_band(angle_rad=-np.deg2rad(25.0), width=3, peak=0.5, centre_rc=(7.5, 4.0))
    stripes = np.zeros((16, 16))
    stripes[::2, 12:] = 0.045  # under DEFAULT_THRESHOLD (0.05), on columns the band misses
    assert merge_pads(band)[:, 12:].max() == 0.0
    frame = band + np.stack((stripes, np.fliplr(stripes)))
    clean = StructureTensorEstimator().estimate(band, WRENCH, R_WG)
    striped = StructureTensorEstimator().estimate(frame, WRENCH, R_WG)
    assert abs(in_hand_deg(clean) - 25.0) < 3.0
    np.testing.assert_array_equal(striped.R_gripper_placing, clean.R_gripper_placing)
