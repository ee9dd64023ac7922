"""Scene ensemble: deterministic members, disjoint splits, and each factor's range covered over 50 draws."""

from __future__ import annotations

from collections import Counter

import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.scene.ensemble import member_seed, member_spec
from photogrammetry.scene.spec import spec_from_json
from photogrammetry.scene.textures import photo_path
from photogrammetry.scene.visibility import person_visible, seen_long_enough, unobstructed, view_of

N_DRAWS = 50


@pytest.fixture(scope="module")
def draws():
    specs = [member_spec("train", i) for i in range(N_DRAWS)]
    return specs, [s.extra["draw"] for s in specs]


def test_member_is_deterministic_and_round_trips() -> None:
    a, b = member_spec("test", 3), member_spec("test", 3)
    assert a == b
    assert spec_from_json(a.to_json()) == a
    assert member_spec("test", 4) != a


def test_splits_and_kinds_have_disjoint_seeds() -> None:
    train = {member_seed("train", i) for i in range(500)}
    test = {member_seed("test", i) for i in range(500)}
    crowd = {member_seed("test", i, "crowd") for i in range(500)}
    assert len(train) == len(test) == len(crowd) == 500
    assert not train & test and not test & crowd and not train & crowd


def test_bad_split_kind_or_index_is_an_input_error() -> None:
    for args in (("dev", 0), ("test", -1), ("test", 1.5)):
        with pytest.raises(InputError):
            member_seed(*args)
    with pytest.raises(InputError):
        member_seed("test", 0, "mob")


def _covers(values, lo: float, hi: float, fraction: float = 0.7) -> None:
    """Values stay inside [lo, hi] and span at least ``fraction`` of it."""
    v = np.asarray(values, dtype=float)
    assert v.min() >= lo - 1e-9 and v.max() <= hi + 1e-9, (v.min(), v.max(), lo, hi)
    assert (v.max() - v.min()) >= fraction * (hi - lo), (v.min(), v.max(), lo, hi)


def test_rig_factors_cover_their_ranges(draws) -> None:
    _, d = draws
    _covers([x["camera_height_m"] for x in d], 3.0, 15.0)
    _covers([x["base_m"] for x in d], 1.0, 8.0, 0.6)
    _covers([x["convergence_deg"] for x in d], 0.0, 45.0)
    _covers([x["hfov_deg"] for x in d], 40.0, 85.0)
    _covers([x["left_roll_deg"] for x in d] + [x["right_roll_deg"] for x in d], -6.0, 6.0, 0.5)
    _covers([x["left_pitch_error_deg"] for x in d], -4.0, 4.0, 0.4)
    _covers([x["left_k1"] for x in d], -0.35, 0.08, 0.6)
    _covers([x["left_p1"] for x in d], -1.6e-3, 1.6e-3, 0.4)  # N(0, 4e-4): 4 sigma
    _covers([x["noise_dn"] for x in d], 0.8, 4.0)
    sizes = Counter((x["width_px"], x["height_px"]) for x in d)
    assert {(640, 480), (1024, 768), (1280, 720), (1920, 1080)} <= set(sizes)
    assert {x["codec"] for x in d} == {"mjpg", "h264"}
    _covers([x["quality"] for x in d if x["codec"] == "mjpg"], 55, 95)
    _covers([x["quality"] for x in d if x["codec"] == "h264"], 16, 30)
    fps = {x["fps"] for x in d}
    assert min(fps) == 5.0 and max(fps) == 30.0 and len(fps) >= 5
    assert sum(x["left_dropped"] + x["right_dropped"] > 0 for x in d) >= 5
    assert 0.3 <= np.mean([x["paper_class"] for x in d]) <= 0.7


def test_people_factors_cover_their_ranges(draws) -> None:
    specs, d = draws
    counts = Counter(x["n_people"] for x in d)
    assert set(counts) == set(range(1, 7))
    heights = [h for x in d for h in x["person_height_m"]]
    _covers(heights, 1.5, 2.0, 0.85)
    _covers([b for x in d for b in x["person_build"]], 0.85, 1.25, 0.8)
    _covers([s for x in d for s in x["person_speed_mps"]], 0.5, 2.0, 0.85)
    assert {b for x in d for b in x["person_bag"]} == {"none", "backpack", "shoulder", "hand"}
    assert {p for x in d for p in x["person_path"]} == {"across", "radial", "diagonal", "curve", "stop-and-go"}
    assert sum(x["paths_border"] for x in d) >= 10
    assert sum(x["paths_camouflage"] for x in d) >= 10
    assert sum(x["occluder_in_front"] for x in d) >= 10
    assert all(sum(p.antenna for p in s.people) <= 1 for s in specs)
    crowd = member_spec("test", 0, "crowd").extra["draw"]
    assert 30 <= crowd["n_people"] <= 50


def test_world_light_and_distractors_cover_their_kinds(draws) -> None:
    _, d = draws
    assert {x["ground"] for x in d} == {"paving", "asphalt", "gravel", "grass", "photo"}
    assert {x["wall"] for x in d} >= {"brick", "plaster", "concrete", "metal", "photo"}
    assert {x["light"] for x in d} == {"day", "overcast", "dusk", "night"}
    _covers([x["sun_azimuth_deg"] for x in d], 0.0, 360.0, 0.8)
    _covers([x["sun_elevation_deg"] for x in d if x["light"] == "day"], 15.0, 70.0, 0.7)
    assert sum(x["n_clouds"] > 0 for x in d) >= 3 and sum(x["drift"] > 0 for x in d) >= 5
    assert all(x["n_lamps"] >= 1 for x in d if x["light"] == "night")
    for k in ("flag", "bush", "vehicle", "bird"):
        assert sum(x.get(f"n_{k}", 0) for x in d) >= 3, k
    assert sum(x["n_posts"] > 0 for x in d) >= 20 and sum(x["n_cars"] > 0 for x in d) >= 15


def test_walkers_come_wholly_into_both_views_within_the_clip(draws) -> None:
    specs, _ = draws
    seen = [[seen_long_enough(p, [view_of(c) for c in s.cameras], s.video.seconds) for p in s.people] for s in specs]
    assert all(any(m) for m in seen)
    assert np.mean([x for m in seen for x in m]) >= 0.97


def test_every_member_has_a_common_view_with_control_inside_it(draws) -> None:
    specs, _ = draws
    for s in specs:
        views = [view_of(c) for c in s.cameras]
        targets = np.array([t.centre_m[:2] for t in s.world.targets])
        seen = person_visible(views, targets, height_m=0.0)
        assert seen.all(axis=1).mean() >= 0.75, s.name
        # no parked car, crate or wall stands between a camera and a plate
        assert len(unobstructed(targets, s.cameras, list(s.world.boxes), [])) == len(targets), s.name
        roles = Counter(t.role for t in s.world.targets)
        assert roles["control"] >= 4 and roles["check"] >= 3, s.name


def test_a_dozen_members_hold_every_stratum_twice() -> None:
    d = [member_spec("test", i).extra["draw"] for i in range(12)]
    assert sum(x["paper_class"] for x in d) == 6
    lights = Counter(x["light"] for x in d)
    assert lights["day"] == 6 and lights["night"] == lights["overcast"] == lights["dusk"] == 2
    # the paper class meets its definition: base >= 2 m, image >= 1024x768
    for x in d:
        if x["paper_class"]:
            assert x["base_m"] >= 2.0 and x["width_px"] >= 1024 and x["height_px"] >= 720


@pytest.mark.parametrize("index", [2, 6])  # a night member (lamps, H.264) and a day member (MJPG, photo textures)
def test_a_member_renders_byte_identically(tmp_path, index: int) -> None:
    import filecmp

    from photogrammetry.scene import render_spec
    from photogrammetry.scene.ensemble import reduced

    spec = reduced(member_spec("test", index), 160, 0.6)
    if spec.world.photo and not photo_path(spec.world.photo).is_file():
        pytest.skip(f"member textures with a real photo not found here: {spec.world.photo}")
    a, b = render_spec(spec, tmp_path / "a").root, render_spec(spec, tmp_path / "b").root
    files = sorted(str(p.relative_to(a)) for p in a.rglob("*") if p.is_file())
    assert files == sorted(str(p.relative_to(b)) for p in b.rglob("*") if p.is_file()) and len(files) > 40
    _, mismatch, errors = filecmp.cmpfiles(a, b, files, shallow=False)
    assert not mismatch and not errors
