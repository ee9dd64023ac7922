"""The MEVA 2018-03 scene (real data, read in place): triangulated landmarks against the published model,
and the 8-camera network adjusted to the map-picked GCPs. Skips when ../shared/data is absent."""

from __future__ import annotations

import numpy as np
import pytest

from photogrammetry.pipeline.evaluation import meva


@pytest.fixture(scope="module")
def scene(shared_data):
    return meva.load_scene(shared_data / meva.SCENE)


@pytest.fixture(scope="module")
def points(scene):
    return meva.triangulate(scene)


@pytest.mark.shared_data
def test_the_published_reference_is_reproduced(scene):
    published = dict(zip(scene.landmark_id.tolist(), scene.landmark_xyz_m))
    ref = meva.reprojection_by_camera(scene.cameras, scene.observations, published)
    assert ref["all"]["n"] == 193  # the README: 193 observations, RMS 1.08 px, median 0.28 px
    assert abs(ref["all"]["rms_px"] - 1.08) < 0.005 and abs(ref["all"]["median_px"] - 0.28) < 0.005
    assert abs(ref["G505"]["rms_px"] - 2.92) < 0.005 and len(scene.cameras) == 8


@pytest.mark.shared_data
def test_landmarks_agree_with_the_published_model_within_its_residual(scene, points):
    cmp = meva.compare_landmarks(scene, points)
    assert cmp["n_common"] == cmp["n_published"] == 82 == int(points.solved.sum())
    assert cmp["diff_median_m"] < 0.01 and cmp["diff_max_m"] < 0.1
    # the two models put the landmarks closer together in the images than the published one is to its data
    assert cmp["image_apart"]["rms_px"] < cmp["published"]["all"]["rms_px"]
    assert cmp["image_apart"]["median_px"] < cmp["published"]["all"]["median_px"]
    assert cmp["ours"]["all"]["rms_px"] < 0.6  # least squares through the distortion: below the published 1.08


@pytest.mark.shared_data
def test_network_adjusted_to_the_gcps(scene, points):
    assert meva.gcp_tracks(scene) == {"Subway Sidewalk": "20", "Bus Station Light": "30", "Trailer Light": "24",
                                      "Stop Sign School Parking": "2", "School Outer Circle Light": "58"}
    adj = meva.adjust_to_gcps(scene, points)
    net = adj.result.qc["network"]
    assert net["flagged_observations"] == 0 and 0.5 < net["sigma0"] < 1.0
    after = np.array([g["after_m"] for g in adj.gcp.values()])
    assert np.sqrt(np.mean(np.sum(after**2, axis=1))) < 1.0  # m, GCP σ 1 m
    # the GCPs about geo_origin.txt sit ~(+11.6 E, +14.4 N) m from the published frame (README): every camera
    # moves by about that, turning ~1 deg
    shift = np.array([c["shift_m"] for c in adj.cameras.values()])
    assert np.allclose(shift.mean(axis=0)[:2], [11.6, 14.4], atol=1.0)
    assert all(0.3 < c["rotation_deg"] < 1.5 for c in adj.cameras.values())
