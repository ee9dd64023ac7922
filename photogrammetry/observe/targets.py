"""Target observations of the two cameras' tracks: two-pass association, one-person tests, model error.

0. With the ground test (``geometry.T_world_left``), every track is cut where its rows jump farther than a
   walker moves (``jumps``).
1. A first association with a wide epipolar gate (``GATE_FIRST_PX``) pairs the tracks, whole tracks one to one;
   its paired epochs measure how far the two silhouettes' centroids disagree (``model_error_px``). Further
   pieces of a person (``association.pieces_of_one_person``) wait for the measured gate: under the wide one,
   the free epochs of another person's track pass as often as a piece's do, and would inflate the measurement.
   Without a timestamps file (``estimate_clock``) the right camera's clock offset is first estimated from its
   pairs (``clock_lag``) and, when determined, added to the right camera's times and the first pass repeated;
   either way what is left of the clock error enters the right rows' covariance (``timing_error``).
2. The second pass gates each epoch at ``GATE_SIGMAS`` of that disagreement (the symmetric epipolar distance
   of two isotropic errors of σ each is N(0, 2σ²)) and, with a ``PersonGeometry``, runs the one-person tests
   (``one_person``) with the tracker covariance plus the measured model error; a track's further pieces join
   here. A pair whose epochs fail in a run is cut at the identity switch and its pieces associated again
   (``switches``, up to ``SWITCH_ROUNDS``).
3. Tracks seen by one camera only are kept only when their boxes are a person's height over the ground plane
   (``lone_tracks``): nothing else tests them.
4. The model error is split (``centroid_offset``): its white share is added to every target measurement's
   covariance, its time-correlated share (σ_b, τ) goes to the adjustment as a Gauss–Markov offset per camera.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from photogrammetry.adjustment.build import fit_ground_plane
from photogrammetry.adjustment.coverage import DEFAULT_HEIGHTS_M
from photogrammetry.association import Association, CameraTracks, associate, epipolar_distance_px, paired_rows
from photogrammetry.camera import CameraModel, StereoCalibration
from photogrammetry.observations import Observations
from photogrammetry.observe.centroid_offset import MEDIAN_CHI2_1, CentroidOffset, estimate_offset
from photogrammetry.observe.clock_lag import estimate_clock_offset
from photogrammetry.observe.head import HEAD_CENTRE_BAND_M, HEAD_RADIUS_M, head_centre_observations
from photogrammetry.observe.jumps import cut_jumps
from photogrammetry.observe.lone_tracks import lone_track_records
from photogrammetry.observe.one_person import PersonGeometry, rays_meet
from photogrammetry.observe.switches import split_switched_pairs
from photogrammetry.observe.timing_error import timing_sigma_s, with_timing_error
from photogrammetry.poses import invert
from photogrammetry.resection import MIN_POINTS, resect

GATE_MIN_PX = 3.0  # smallest epipolar gate of a left-right pair (px)
GATE_FIRST_PX = 20.0  # gate of the first association pass, which measures the silhouettes' disagreement (px)
GATE_SIGMAS = 4.0  # the gate in σ of the symmetric epipolar distance of the targets' model error
SWITCH_ROUNDS = 3  # cut-and-associate-again rounds (a cut piece may pair with a track that then switches)
TARGET_POINTS = ("head", "centroid")  # what a target measurement is of (``associate_targets``)


def person_geometry(left_camera: CameraModel, control_xyz_m: np.ndarray, marked_xyz_m: np.ndarray,
                    marked_uv_px: np.ndarray) -> PersonGeometry:
    """The one-person tests' world: the left camera resected on its control marks (local ENU) and the ground
    plane of the control points. Without ≥ 4 marks or a fittable plane: box tests only."""
    plane = fit_ground_plane(np.asarray(control_xyz_m, float)) if len(control_xyz_m) >= 3 else None
    if plane is None or len(marked_xyz_m) < MIN_POINTS:
        return PersonGeometry()
    T_cam_world, _ = resect(left_camera, marked_xyz_m, marked_uv_px)
    return PersonGeometry(invert(T_cam_world), plane)


def model_error_px(obs: Observations, stereo: StereoCalibration) -> float:
    """σ (px, per axis) of the silhouette-centroid model error from the paired epochs' epipolar distances.

    The two cameras' silhouette centroids are not images of one 3D point, so a target measurement errs by more
    than the tracker's centroid noise. For isotropic per-view errors of σ the symmetric distance is N(0, 2σ²):
    σ² = median(d²) / (2 · 0.455). 0 with < 5 paired epochs.
    """
    left, right, il, ir = paired_rows(obs, stereo)
    if len(il) < 5:
        return 0.0
    d = epipolar_distance_px(stereo, left.uv_px[il], right.uv_px[ir])
    return float(np.sqrt(np.median(d**2) / (2 * MEDIAN_CHI2_1)))


def with_model_error(obs: Observations, sigma_px: float) -> Observations:
    """The table with σ² (px²) added to every row's covariance."""
    return Observations(obs.camera_names, obs.camera, obs.frame, obs.t_s, obs.point_id, obs.kind, obs.uv_px,
                        obs.cov_px2 + sigma_px**2 * np.eye(2))


@dataclass(frozen=True)
class KnownModelError:
    """A pair's model error as a finished run measured it (its ``association.json``): the second pass's gate
    (``gate_px``), the model error σ (``sigma_px``, per axis) and its white share (``white_px``, added to each
    row's covariance). With it ``associate_pair`` measures none of them again (live mode: the site's, not a few
    seconds' worth)."""

    gate_px: float
    sigma_px: float
    white_px: float

    @classmethod
    def from_summary(cls, summary: dict | None) -> KnownModelError | None:
        """From a pair's association summary; None when the run measured no model error there."""
        if not summary or not summary.get("gate_px") or summary.get("model_sigma_px") is None:
            return None
        offset = summary.get("centroid_offset") or {}
        sigma = float(summary["model_sigma_px"])
        return cls(float(summary["gate_px"]), sigma, float(offset.get("white_px", sigma)))


@dataclass(frozen=True)
class PairTargets:
    """What ``associate_pair`` returns: the target rows of both cameras, the summary written to
    association.json, and the left camera's tracks as cut (at jumps and identity switches; the rows' track ids
    are the ids in the target rows' point ids)."""

    observations: Observations
    summary: dict
    left_pieces: CameraTracks


def associate_targets(left: CameraTracks, right: CameraTracks, stereo: StereoCalibration,
                      geometry: PersonGeometry | None = None, point: str = "centroid",
                      estimate_clock: bool = False) -> tuple[Observations, dict]:
    """``associate_pair``'s target rows and summary."""
    pair = associate_pair(left, right, stereo, geometry, point, estimate_clock)
    return pair.observations, pair.summary


def associate_pair(left: CameraTracks, right: CameraTracks, stereo: StereoCalibration,
                   geometry: PersonGeometry | None = None, point: str = "centroid",
                   estimate_clock: bool = False, known: KnownModelError | None = None) -> PairTargets:
    """Both passes (module docstring) for one pair of cameras.

    ``estimate_clock``: the right camera's times are its own nominal stamps (no timestamps file): its clock
    offset is estimated from the first pass's pairs (``clock_lag``) and, when determined, added to its times
    before the first pass is repeated and the rest runs; the summary's ``clock`` records it.

    ``point``: what the tracks' ``uv_px`` measure: ``"centroid"`` (the silhouette centroid) or ``"head"`` (the
    top of the head; the rows returned are then the head centre's images, ``photogrammetry.observe.head``, and
    the one-person tests expect the rays to meet at a head's height).

    ``known``: the gate and model error a finished run measured (``KnownModelError``): the first pass, which
    only measures them, and their measurement at the end are skipped (no clock is estimated then)."""
    if point not in TARGET_POINTS:
        raise ValueError(f"point must be one of {TARGET_POINTS}, got {point!r}")
    if point == "head" and geometry is not None:
        geometry = replace(geometry, centre_band_m=HEAD_CENTRE_BAND_M)
    left, right, jumps = cut_tracks_at_jumps(left, right, stereo, geometry, point)
    clock = None
    if known is None:
        loose = GATE_FIRST_PX / (GATE_SIGMAS * np.sqrt(2.0))  # the σ the first gate stands for
        first = associate(left, right, stereo, gate_px=GATE_FIRST_PX, geometry=geometry, model_sigma_px=loose,
                          pieces=False)
        if estimate_clock:
            clock = estimate_clock_offset(left, right, stereo, [(la, rb) for la, rb, _ in first.pairs])
            shift_s = clock.offset_s if clock.determined else 0.0
            right = with_timing_error(replace(right, t_s=right.t_s + shift_s),
                                      timing_sigma_s(clock.to_dict(), clock.determined))
            if clock.determined:
                first = associate(left, right, stereo, gate_px=GATE_FIRST_PX, geometry=geometry,
                                  model_sigma_px=loose, pieces=False)
        sigma_px = model_error_px(first.observations, stereo)
        gate_px = float(np.clip(GATE_SIGMAS * np.sqrt(2.0) * sigma_px, GATE_MIN_PX, GATE_FIRST_PX))
    else:
        sigma_px, gate_px = known.sigma_px, known.gate_px
    assoc = associate(left, right, stereo, gate_px=gate_px, geometry=geometry, model_sigma_px=sigma_px)
    cuts, apart = list(jumps["cuts"]), set()
    for _ in range(SWITCH_ROUNDS):
        left, right, new, two_people = split_switched_pairs(assoc, left, right, gate_px, GATE_FIRST_PX, cuts)
        if not new:
            break
        cuts += new
        apart |= two_people
        assoc = associate(left, right, stereo, gate_px=gate_px, geometry=geometry, model_sigma_px=sigma_px,
                          apart=frozenset(apart))
    obs, lone = drop_lone_non_persons(assoc, left, right, stereo, geometry)
    head = None
    if point == "head":
        obs, head = head_centre_observations(obs, stereo, geometry)
    if known is None:
        sigma_px = model_error_px(obs, stereo)
        offset = centroid_offset(obs, stereo)
        white_px = sigma_px if offset is None else offset.white_px
    else:
        offset, white_px = None, known.white_px
    out = summary(assoc, sigma_px, gate_px, geometry)
    switches = [c.to_dict() for c in cuts[len(jumps["cuts"]):]]
    out.update(point=point, head=head, lone_tracks=lone, switch_cuts=switches,
               clock=None if clock is None else clock.to_dict(),
               jumps={"cuts": [c.to_dict() for c in jumps["cuts"]], "glitch_rows": jumps["glitch_rows"]})
    out["centroid_offset"] = None if offset is None else offset.to_dict()
    return PairTargets(with_model_error(obs, white_px), out, left)


def cut_tracks_at_jumps(left: CameraTracks, right: CameraTracks, stereo: StereoCalibration,
                        geometry: PersonGeometry | None, point: str) -> tuple[CameraTracks, CameraTracks, dict]:
    """Both cameras' tracks cut at their jumps (``jumps``), the rays cut at the tracked point's height: the
    head top (``point`` "head": the rows are the top of the head) or the centroid's. Needs the ground test.
    Returns the tracks and a summary: the cuts and the glitch rows dropped per camera."""
    if geometry is None or geometry.T_world_left is None:
        return left, right, {"cuts": [], "glitch_rows": {}}
    height = jump_height_m(point)
    T_right = geometry.T_world_left @ invert(stereo.T_right_left)
    left, cl, gl = cut_jumps(left, stereo.left.camera, geometry.T_world_left, geometry.ground_plane, height)
    right, cr, gr = cut_jumps(right, stereo.right.camera, T_right, geometry.ground_plane, height)
    return left, right, {"cuts": cl + cr, "glitch_rows": {left.camera: gl, right.camera: gr}}


def jump_height_m(point: str) -> float:
    """Height (m) above the ground at which the jump test cuts a row's ray: the head top's (``point`` "head": the
    rows are the top of the head) or the centroid's."""
    return DEFAULT_HEIGHTS_M[point][0] + (HEAD_RADIUS_M if point == "head" else 0.0)


def drop_lone_non_persons(assoc: Association, left: CameraTracks, right: CameraTracks, stereo: StereoCalibration,
                          geometry: PersonGeometry | None) -> tuple[Observations, list[dict]]:
    """The association's rows without the tracks seen by one camera only whose boxes are no person's height
    (``lone_tracks``); needs the ground test (``geometry.T_world_left``) and boxes, else keeps all. Returns the
    rows and a record per lone track tested."""
    obs = assoc.observations
    if geometry is None or geometry.T_world_left is None:
        return obs, []
    paired_left = {la for la, _, _ in assoc.pairs}
    paired_right = {rb for _, rb, _ in assoc.pairs}
    T_world = {left.camera: geometry.T_world_left,
               right.camera: geometry.T_world_left @ invert(stereo.T_right_left)}
    cams = {left.camera: stereo.left.camera, right.camera: stereo.right.camera}
    records, drop = [], []
    for tracks, paired, ids in ((left, paired_left, None), (right, paired_right, assoc.right_track_ids)):
        if tracks.box_xywh_px is None:
            continue
        mine = lone_track_records(tracks, cams[tracks.camera], T_world[tracks.camera], geometry, paired)
        records += mine
        drop += [f"trk{r['track'] if ids is None else ids[r['track']]}@" for r in mine if not r["person"]]
    if not drop:
        return obs, records
    keep = ~np.array([any(p.startswith(d) for d in drop) for p in obs.point_id.tolist()], dtype=bool)
    return obs.select(keep), records


def centroid_offset(obs: Observations, stereo: StereoCalibration) -> CentroidOffset | None:
    """The offset process fitted to the paired epochs of ``obs`` (target rows of both cameras; a pair label
    is the target id's track part ``trkN``)."""
    left, right, il, ir = paired_rows(obs, stereo)
    if len(il) < 5:
        return None
    xyz = rays_meet(stereo, stereo.left.camera.normalized_from_pixels(left.uv_px[il]),
                    stereo.right.camera.normalized_from_pixels(right.uv_px[ir]))
    track = np.array([p.split("@", 1)[0] for p in left.point_id[il].tolist()])
    return estimate_offset(stereo, left.uv_px[il], right.uv_px[ir], xyz[:, 2], left.t_s[il], track)


def summary(assoc: Association, sigma_px: float, gate_px: float, geometry: PersonGeometry | None) -> dict:
    return {"pairs": [list(p) for p in assoc.pairs], "paired_epochs": assoc.n_paired_epochs,
            "gated_epochs": assoc.n_gated_epochs, "model_sigma_px": sigma_px, "gate_px": gate_px,
            "one_person": None if geometry is None else {
                "ground_test": geometry.T_world_left is not None,
                "rejected_pairs": [{"left": la, "right": rb, "epochs": n, "consistent_fraction": f, "reasons": r}
                                   for la, rb, n, f, r in assoc.rejected_pairs],
                "inconsistent_epochs": assoc.n_inconsistent_epochs,
                "inconsistent_reasons": assoc.inconsistent_reasons or {},
                "why": "a pair is one person when >= {:.0%} of its epochs pass chi2 at {:.3f} of: rays meeting "
                       "{:.2f}-{:.2f} m above the ground, one body height {:.1f}-{:.1f} m from both boxes".format(
                           geometry.min_consistent_fraction, geometry.alpha, *geometry.centre_band_m,
                           *geometry.body_height_m)}}
