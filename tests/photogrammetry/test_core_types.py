"""Core types: validation at construction and conversions that must round-trip."""

import gtsam
import numpy as np
import pytest

from photogrammetry import poses
from photogrammetry.camera import Calibration, CameraModel, StereoCalibration
from photogrammetry.errors import InputError
from photogrammetry.observations import Observations
from photogrammetry.points import ControlPoint, Trajectory

K = [[1300.0, 0, 512], [0, 1301.0, 384], [0, 0, 1]]


def test_camera_projection_and_undistortion_round_trip():
    cam = CameraModel("left", 1024, 768, K, [-0.2, 0.05, 1e-3, -5e-4, 0.01])
    rng = np.random.default_rng(0)
    pts = np.column_stack([rng.uniform(-3, 3, 50), rng.uniform(-2, 2, 50), rng.uniform(5, 15, 50)])
    xy = cam.normalized_from_pixels(cam.project(pts))
    np.testing.assert_allclose(xy, pts[:, :2] / pts[:, 2:], atol=1e-10)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        (dict(K=[[0, 0, 1], [0, 1, 1], [0, 0, 1]]), "fx,fy>0"),
        (dict(dist=[0.1, 0.2, 0.3]), "distortion coefficients"),
        (dict(width_px=0), "width_px"),
        (dict(K=[[np.nan, 0, 1], [0, 1, 1], [0, 0, 1]]), "NaN"),
    ],
)
def test_camera_rejects_bad_input(kwargs, message):
    args = dict(name="c", width_px=640, height_px=480, K=K, dist=np.zeros(5)) | kwargs
    with pytest.raises(InputError, match=message):
        CameraModel(**args)


def test_calibration_rejects_unknown_parameter_and_mismatched_views():
    cam = CameraModel("c", 640, 480, K)
    with pytest.raises(InputError, match="unknown parameter"):
        Calibration(cam, {"focal": 1.0}, 0.3)
    with pytest.raises(InputError, match="per-view"):
        Calibration(cam, {"fx": 1.0}, 0.3, per_view_rms_px=(0.1, 0.2), views=("a",))


def test_stereo_baseline_and_rotation_check():
    cam = CameraModel("c", 640, 480, K)
    cal = Calibration(cam, {}, 0.2)
    st = StereoCalibration(cal, cal, np.eye(3), [-2.0, 0.0, 0.0], 0.3)
    assert st.baseline_m == pytest.approx(2.0)
    with pytest.raises(InputError, match="rotation"):
        StereoCalibration(cal, cal, 2 * np.eye(3), [1, 0, 0], 0.3)


def test_observations_table_dense_and_select():
    obs = Observations.from_rows(
        ["left", "right"],
        [
            ("left", 0, 0.0, "p1", "tie", 10.0, 20.0, 0.5),
            ("right", 0, 0.0, "p1", "tie", 11.0, 21.0, 0.5),
            ("left", 1, 0.1, "t@1", "target", 30.0, 40.0, np.diag([1.0, 4.0])),
        ],
    )
    dense, ids = obs.dense()
    assert dense.shape == (2, 2, 2) and list(ids) == ["p1", "t@1"]
    assert np.isnan(dense[1, 1]).all() and dense[0, 1].tolist() == [30.0, 40.0]
    assert len(obs.of_kind("target")) == 1
    np.testing.assert_allclose(obs.sigma_px, [0.5, 0.5, np.sqrt(2.5)])
    both = Observations.concat([obs, obs.of_camera("right")])
    assert len(both) == 4
    with pytest.raises(InputError, match="twice"):
        both.dense()


def test_observations_reject_bad_rows():
    with pytest.raises(InputError, match="camera 'middle'"):
        Observations.from_rows(["left"], [("middle", 0, 0.0, "p", "tie", 1, 2, 0.5)])
    with pytest.raises(InputError, match="kind"):
        Observations.from_rows(["left"], [("left", 0, 0.0, "p", "blob", 1, 2, 0.5)])
    with pytest.raises(InputError, match="NaN"):
        Observations.from_rows(["left"], [("left", 0, 0.0, "p", "tie", np.nan, 2, 0.5)])


def test_control_point_and_trajectory_validation():
    cp = ControlPoint("A", [23.7, 37.9, 150.0], "EPSG:4979", 0.005, "check")
    assert cp.sigma_m.tolist() == [0.005] * 3
    with pytest.raises(InputError, match="role"):
        ControlPoint("A", [0, 0, 0], "local-enu", 0.01, "tie")
    traj = Trajectory(1, [0.0, 0.1], [0, 1], np.zeros((2, 3)), np.tile(np.eye(3) * 1e-4, (2, 1, 1)), [2, 2])
    np.testing.assert_allclose(traj.sigma_m, 0.01)
    with pytest.raises(InputError, match="increasing"):
        Trajectory(1, [0.1, 0.0], [0, 1], np.zeros((2, 3)), np.zeros((2, 3, 3)), [2, 2])


def test_pose_conversions_round_trip_and_agree_with_projection():
    rng = np.random.default_rng(1)
    rvec, tvec = rng.normal(size=3) * 0.4, rng.normal(size=3) * 3
    pose = poses.pose3_from_rvec_tvec(rvec, tvec)
    r2, t2 = poses.rvec_tvec_from_pose3(pose)
    np.testing.assert_allclose(r2, rvec, atol=1e-12)
    np.testing.assert_allclose(t2, tvec, atol=1e-12)
    # A world point seen through OpenCV's pose and through GTSAM's camera lands on the same pixel.
    cam = CameraModel("c", 1024, 768, K, [-0.1, 0.02, 1e-3, 1e-3])
    X = poses.camera_centre_m(poses.T_cam_world_from_rvec_tvec(rvec, tvec))
    X = X + poses.invert(poses.T_cam_world_from_rvec_tvec(rvec, tvec))[:3, :3] @ np.array([0.3, -0.2, 8.0])
    import cv2

    uv_cv = cv2.projectPoints(X.reshape(1, 1, 3), rvec, tvec, cam.K, cam.dist)[0].ravel()
    cal = gtsam.Cal3DS2(cam.fx, cam.fy, 0.0, cam.cx, cam.cy, *cam.dist[:4])
    uv_gt = gtsam.PinholeCameraCal3DS2(pose, cal).project(gtsam.Point3(*X))
    np.testing.assert_allclose(uv_gt, uv_cv, atol=1e-8)
    with pytest.raises(InputError, match="rigid"):
        poses.invert(np.ones((4, 4)))
