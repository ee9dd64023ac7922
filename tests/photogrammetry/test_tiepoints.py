"""Tie points on rendered views of a textured wall: matches agree with the true homography, movers drop out."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.tiepoints import detect_features, match_features, match_pair, tie_observations

W, H = 640, 480
K = np.array([[800.0, 0, 320], [0, 800.0, 240], [0, 0, 1]])


def _texture(rng, size=1024):
    t = rng.uniform(0, 255, (size // 8, size // 8)).astype(np.float32)
    t = cv2.resize(t, (size, size), interpolation=cv2.INTER_CUBIC)
    t += cv2.GaussianBlur(rng.uniform(0, 255, (size, size)).astype(np.float32), (0, 0), 2.0)
    return cv2.normalize(t, None, 0, 255, cv2.NORM_MINMAX).astype(np.uint8)


def _homography(cam_x_m: float, yaw_deg: float, size=1024) -> np.ndarray:
    """Texture pixel (s, t) → image pixel for a wall 10 m ahead spanning 12 m."""
    scale = 12.0 / size
    M = np.array([[scale, 0, -6.0], [0, scale, -6.0], [0, 0, 10.0], [0, 0, 1.0]])  # camera-0 frame (x, y, z, 1)
    a = np.radians(yaw_deg)
    R = np.array([[np.cos(a), 0, -np.sin(a)], [0, 1, 0], [np.sin(a), 0, np.cos(a)]])
    Rt = np.column_stack([R, -R @ np.array([cam_x_m, 0, 0])])
    return K @ Rt @ M


@pytest.fixture(scope="module")
def views():
    rng = np.random.default_rng(0)
    tex = _texture(rng)
    Hl, Hr = _homography(-1.0, -5.0), _homography(1.0, 5.0)
    frames_l, frames_r = [], []
    for k in range(6):
        fl = cv2.warpPerspective(tex, Hl, (W, H)).astype(np.float32)
        fr = cv2.warpPerspective(tex, Hr, (W, H)).astype(np.float32)
        for f in (fl, fr):  # sensor noise and a bright "walker" moving across
            f += rng.normal(0, 2.0, f.shape)
            cv2.rectangle(f, (60 + 70 * k, 200), (110 + 70 * k, 330), 255.0, -1)
        frames_l.append(np.clip(fl, 0, 255).astype(np.uint8))
        frames_r.append(np.clip(fr, 0, 255).astype(np.uint8))
    return frames_l, frames_r, Hl, Hr


def _transfer(Hl, Hr, uv):
    p = np.column_stack([uv, np.ones(len(uv))]) @ (Hr @ np.linalg.inv(Hl)).T
    return p[:, :2] / p[:, 2:]


@pytest.mark.parametrize("detector", ["sift", "orb"])
def test_matches_agree_with_true_geometry(views, detector):
    frames_l, frames_r, Hl, Hr = views
    m = match_pair(frames_l[0], frames_r[0], detector=detector)
    assert len(m.uv_left_px) > 50
    err = np.linalg.norm(_transfer(Hl, Hr, m.uv_left_px) - m.uv_right_px, axis=1)
    assert np.median(err) < 1.0 and np.mean(err < 3.0) > 0.95


def test_tie_observations_kept_across_time(views):
    frames_l, frames_r, Hl, Hr = views
    obs = tie_observations(frames_l, frames_r)
    assert set(obs.kind.tolist()) == {"tie"} and np.all(obs.frame == -1)
    uv, ids = obs.dense()
    assert len(ids) > 50
    err = np.linalg.norm(_transfer(Hl, Hr, uv[0]) - uv[1], axis=1)
    assert np.median(err) < 0.5
    # averaged over 6 frames: σ well below a single detection's
    assert np.median(obs.sigma_px) < 0.3
    # nothing on the moving box survives: in frame 0 it covers x in [60, 110], y in [200, 330], then moves on
    on_box = (uv[0, :, 0] > 55) & (uv[0, :, 0] < 115) & (uv[0, :, 1] > 195) & (uv[0, :, 1] < 335)
    assert not on_box.any()


def test_features_detected_ahead_give_the_same_tie_points(views):
    frames_l, frames_r, _, _ = views
    ahead = (detect_features(frames_l[0]), detect_features(frames_r[0]))
    a, b = tie_observations(frames_l, frames_r), tie_observations(frames_l, frames_r, features=ahead)
    assert a.point_id.tolist() == b.point_id.tolist()
    assert np.array_equal(a.uv_px, b.uv_px) and np.array_equal(a.cov_px2, b.cov_px2)


def test_bad_input():
    with pytest.raises(InputError, match="frame counts"):
        tie_observations([], [])
    flat = np.full((H, W), 128, np.uint8)
    with pytest.raises(InputError, match="features"):
        match_pair(flat, flat)
    with pytest.raises(InputError, match="detector"):
        match_pair(flat, flat, detector="surf")
    with pytest.raises(InputError, match="cannot match sift features with orb"):
        match_features(detect_features(flat), detect_features(flat, "orb"))
