"""Which cameras see a person wholly, and the rig description's reader."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from photogrammetry.camera import CameraModel
from photogrammetry.errors import InputError
from photogrammetry.planning.grid import (
    Person,
    PixelNoise,
    ground_point,
    plan_grid,
    predict,
    predict_with_height,
    sees,
    wholly_visible,
)
from photogrammetry.planning.precision import TrackModel
from photogrammetry.planning.rig import read_rig
from tests.planning._rig import RIG_TOML, rig_site, write_rig


def test_a_person_in_front_is_seen_by_both_and_one_behind_by_none(tmp_path):
    site = rig_site(tmp_path)
    assert wholly_visible(site, 0.0, 10.0, Person()) == ("left", "right")
    assert wholly_visible(site, 0.0, -5.0, Person()) == ()


def test_a_person_clipped_by_the_border_is_not_wholly_seen(tmp_path):
    site = rig_site(tmp_path)
    cam = site.cameras[0]
    es = np.linspace(-15, 15, 301)
    inside = [bool(wholly_visible(site, e, 10.0, Person()).count("left")) for e in es]
    edge = int(np.flatnonzero(np.diff(np.array(inside, int)) == -1)[-1])  # last cell seen before the border

    def box_uv(e):
        corners = [ground_point(site, e + de, 10.0 + dn, h) for de in (-0.25, 0.25) for dn in (-0.25, 0.25)
                   for h in (0.0, 1.75)]
        return cam.project(np.array(corners))

    def inside_image(uv):
        return np.all((uv >= -0.5) & (uv <= np.array([cam.camera.width_px, cam.camera.height_px]) - 0.5))

    assert inside_image(box_uv(es[edge])) and not inside_image(box_uv(es[edge + 1]))


def test_rays_folded_back_by_the_distortion_polynomial_do_not_count(tmp_path):
    """Far outside the field of view a barrel k1 maps rays back into the image; the lens cannot see them."""
    cam = rig_site(tmp_path).cameras[0]
    bent = replace(cam, camera=CameraModel(cam.name, 1024, 768, cam.camera.K, np.array([-0.6, 0.0, 0.0, 0.0, 0.0])))
    R_world_cam, centre = bent.T_cam_world[:3, :3].T, -bent.T_cam_world[:3, :3].T @ bent.T_cam_world[:3, 3]
    off_axis = centre + R_world_cam @ np.array([1.35 * 5.0, 0.0, 5.0])  # 53° off the axis: 1 − 0.6 r² < 0
    near_axis = centre + R_world_cam @ np.array([0.1 * 5.0, 0.0, 5.0])
    uv = bent.project(off_axis[None])[0]
    assert 0 <= uv[0] < 1024 and 0 <= uv[1] < 768  # the polynomial puts it inside the image ...
    assert not sees(bent, off_axis[None])  # ... but that pixel's ray is another one
    assert sees(bent, near_axis[None])


def test_plan_grid_marks_cells_and_leaves_unseen_ones_empty(tmp_path):
    site = rig_site(tmp_path)
    track = TrackModel(10.0, 21, 0.5, (1.6, 0.12), 0.03)
    grid = plan_grid(site, np.array([0.0, 30.0]), np.array([10.0]), Person(), PixelNoise(1.0, 0.015), track)
    assert grid.cameras[0, 0] == ("left", "right") and grid.cameras[0, 1] == ()
    assert np.all(np.isfinite(grid.cov[0, 0])) and np.all(np.isnan(grid.cov[0, 1]))
    assert grid.cov_motion[0, 0, 0, 0] <= grid.cov[0, 0, 0, 0]


def test_look_at_and_yaw_pitch_give_the_same_camera(tmp_path):
    site = rig_site(tmp_path)
    left = site.cameras[0]
    d = np.array([1.0, 10.0, 1.6 - 4.0])
    yaw = np.degrees(np.arctan2(d[0], d[1]))
    pitch = np.degrees(np.arctan2(-d[2], np.hypot(d[0], d[1])))
    text = f"""
[cameras.left]
size_px = [1024, 768]
f_px = 1300.0
position_m = [-1.0, 0.0, 4.0]
yaw_deg = {yaw}
pitch_deg = {pitch}
"""
    other = read_rig(write_rig(tmp_path, text)).cameras[0]
    np.testing.assert_allclose(other.T_cam_world, left.T_cam_world, atol=1e-12)
    X = np.array([[0.0, 10.0, 1.6]])
    np.testing.assert_allclose(left.project(X)[0], [511.5, 383.5], atol=1e-9)  # the look-at point at the centre


@pytest.mark.parametrize("edit, message", [
    (lambda t: t + "zoom = 2\n", "unknown key"),
    (lambda t: t.replace("look_at_m = [0.0, 10.0, 1.6]", "look_at_m = [0.0, 10.0, 1.6]\nyaw_deg = 3", 1),
     "either look_at_m or yaw_deg"),
    (lambda t: t.replace("f_px = 1300.0\n", "", 1), "f_px missing"),
    (lambda t: t.replace("[1024, 768]", "[1024]", 1), "size_px"),
    (lambda t: t.replace("position_m = [-1.0, 0.0, 4.0]", "position_m = [0.0, 10.0, 1.6]", 1), "own position"),
    (lambda t: t + "[[", "not valid TOML"),
    (lambda t: "ground_u_m = 0\n", "no \\[cameras.NAME\\]"),
])
def test_bad_rig_files_name_the_file_and_the_fix(tmp_path, edit, message):
    path = write_rig(tmp_path, edit(RIG_TOML))
    with pytest.raises(InputError, match=message) as err:
        read_rig(path)
    assert str(path) in str(err.value)


def test_one_camera_cells_take_the_height_the_two_camera_cells_measure(tmp_path):
    site = rig_site(tmp_path)
    track = TrackModel(10.0, 21, 0.5, (1.6, 0.12), 0.03, bias_sigma_m=0.015)
    noise = PixelNoise(1.0, 0.015)
    es, ns = np.arange(-6.0, 6.25, 0.5), np.array([14.0])
    grid = plan_grid(site, es, ns, Person(), noise, track)
    counts = np.array([len(c) for c in grid.cameras[0]])
    assert (counts == 2).any() and (counts == 1).any()
    heights = [predict_with_height(site, ground_point(site, e, 14.0, 1.6), grid.cameras[0, j], noise, track)
               for j, e in enumerate(es) if counts[j] == 2]
    known = tuple(float(np.median([np.sqrt(h[m][3, 3]) for h in heights])) for m in (0, 1))
    np.testing.assert_allclose(grid.known_height_sigma_m, known)
    assert known[1] < 0.12  # two views measure the height better than the prior
    j = int(np.flatnonzero(counts == 1)[0])
    X = ground_point(site, es[j], 14.0, 1.6)
    np.testing.assert_allclose(grid.cov_motion[0, j], predict(site, X, grid.cameras[0, j], noise, track, known)[1])
    lone = predict(site, X, grid.cameras[0, j], noise, track)[1]
    np.testing.assert_allclose(grid.cov_lone_motion[0, j], lone)
    assert np.trace(lone[:2, :2]) > np.trace(grid.cov_motion[0, j][:2, :2])
    assert np.all(np.isnan(grid.cov_lone_motion[0, counts == 2]))
