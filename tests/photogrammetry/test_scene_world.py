"""The scene's static world, light and distractors: WorldSpec/LightSpec adapters, lamps, textures, crowds.

Tiny images (160 x 120) or direct ray calls only; site frame, metres.
"""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.errors import InputError
from photogrammetry.scene import lighting, raycast, textures, world
from photogrammetry.scene.body import Capsules
from photogrammetry.scene.distractors import build_distractors
from photogrammetry.scene.raycast import Lighting
from photogrammetry.scene.rig import PAPER_LEFT, RigGeometry, camera_from_paper, rig_poses_site
from photogrammetry.scene.spec import (
    GROUNDS,
    MATERIALS,
    BoxSpec,
    CloudShadowSpec,
    DistractorSpec,
    LampSpec,
    LightSpec,
    PoleSpec,
    WorldSpec,
)
from photogrammetry.scene.video import CameraRenderer

SIZE = (160, 120)
UP = np.array([0.0, 0.0, 1.0])


def _renderer(scene: world.StaticWorld, light: Lighting, k: int = 1) -> CameraRenderer:
    cam = camera_from_paper("left", PAPER_LEFT, SIZE)
    return CameraRenderer(cam, rig_poses_site(RigGeometry())[0], k, scene, light)


def _figure(x: float, y: float, colour=(0.5, 0.2, 0.1)) -> Capsules:
    """A crude standing person: legs, torso, head (6 capsules) at site (x, y)."""
    a = np.array([[x - 0.1, y, 0.1], [x + 0.1, y, 0.1], [x, y, 1.0], [x, y, 1.62], [x - 0.25, y, 1.35],
                  [x + 0.25, y, 1.35]])
    b = np.array([[x - 0.1, y, 0.85], [x + 0.1, y, 0.85], [x, y, 1.4], [x, y, 1.62], [x - 0.3, y, 0.8],
                  [x + 0.3, y, 0.8]])
    r = np.array([0.08, 0.08, 0.16, 0.11, 0.05, 0.05])
    return Capsules(a, b, r, np.tile(colour, (6, 1)), np.zeros(6))


def test_sun_direction_from_azimuth_and_elevation() -> None:
    assert np.allclose(lighting.sun_direction(90.0, 0.0), [1, 0, 0], atol=1e-12)
    assert np.allclose(lighting.sun_direction(180.0, 30.0), [0, -np.cos(np.radians(30)), 0.5], atol=1e-12)
    assert np.allclose(lighting.sun_direction(0.0, 90.0), [0, 0, 1], atol=1e-12)
    # the LightSpec defaults reproduce the courtyard's historical sun (0.42, -0.50, 0.76)
    light = lighting.lighting_from_spec(LightSpec())
    assert np.allclose(light.s, Lighting().s, atol=2e-4)
    assert (light.sun, light.ambient) == (Lighting().sun, Lighting().ambient)


def test_night_without_lamps_is_dark_and_has_no_direct_sun() -> None:
    light = lighting.lighting_from_spec(LightSpec(sun_elevation_deg=-8.0, sun=0.8, ambient=0.01))
    assert light.sun == 0.0 and not light.sun_up
    r = _renderer(world.courtyard(0), light)
    ground = r.ground_static
    assert ground.any()
    assert float(r.static_linear[ground[:, :, None].repeat(3, 2)[..., 0]].max()) < 0.012
    assert float(r.static_linear.max()) < 0.02  # the sky dims with the ambient too
    assert (r.lit_static & world.LIT_SUN).sum() == 0


def test_lamp_irradiance_follows_inverse_square_and_cosine() -> None:
    flat = world.build_world(WorldSpec(), 0)
    lamp = LampSpec((0.0, 10.0, 5.0), 20.0, colour=(1.0, 0.8, 0.5))
    light = Lighting(sun=0.0, ambient=0.0, lamps=(lamp,))
    pts = np.array([[0.0, 10.0, 0.0], [3.0, 10.0, 0.0], [-2.0, 14.0, 0.0], [1.0, 6.0, 0.0]])
    total, sun, lit = world.irradiance(flat, light, pts, np.tile(UP, (4, 1)))
    d = np.linalg.norm(pts - lamp.position_m, axis=1)
    expected = 20.0 * (5.0 / d) / d**2  # intensity x cos(incidence) / d²
    assert np.allclose(total, expected[:, None] * np.array(lamp.colour), rtol=1e-12)
    assert np.all(sun == 0) and np.all(lit == 1 << 1)
    # a wall facing the lamp at 2 m, and one facing away
    wall = np.array([[2.0, 10.0, 3.0], [2.0, 10.0, 3.0]])
    normals = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])
    e = lighting.lamp_irradiance(lamp, wall, normals)
    dw = np.linalg.norm(wall[0] - lamp.position_m)
    assert e[0] == pytest.approx(20.0 * (2.0 / dw) / dw**2) and e[1] == 0.0
    # a flood light: full inside its cone, dark outside it, nothing above the lamp
    flood = LampSpec((0.0, 10.0, 5.0), 20.0, cone_deg=30.0)
    inside, outside = np.array([[1.0, 10.0, 0.0]]), np.array([[5.0, 10.0, 0.0]])
    di = np.linalg.norm(inside[0] - flood.position_m)
    assert lighting.lamp_irradiance(flood, inside, UP[None])[0] == pytest.approx(20.0 * (5.0 / di) / di**2)
    assert lighting.lamp_irradiance(flood, outside, UP[None])[0] == 0.0
    assert lighting.lamp_irradiance(lamp, np.array([[0.0, 12.0, 6.0]]), -UP[None])[0] == 0.0


def test_pole_under_a_lamp_casts_a_hard_shadow() -> None:
    scene = world.build_world(WorldSpec(poles=(PoleSpec((1.0, 10.0), 0.1, 3.0),)), 0)
    lamp = LampSpec((0.0, 10.0, 4.0), 10.0)
    light = Lighting(sun=0.0, ambient=0.05, lamps=(lamp,))
    # behind the pole as seen from the lamp (the line to the lamp passes x = 1 at z = 2 < 3) and mirrored
    pts = np.array([[2.0, 10.0, 0.0], [-2.0, 10.0, 0.0]])
    total, _, lit = world.irradiance(scene, light, pts, np.tile(UP, (2, 1)))
    sky = 0.05 * np.ones(3)
    assert np.allclose(total[0], sky) and lit[0] == 0
    d = np.sqrt(20.0)
    assert np.allclose(total[1], 0.05 + 10.0 * (4.0 / d) / d**2 * np.array(lamp.colour)) and lit[1] == 1 << 1
    # the same in a render: a dark wedge on the ground behind the pole, under a lit pool of light
    r = _renderer(scene, Lighting(sun=0.0, ambient=0.02, lamps=(LampSpec((0.0, 11.0, 4.0), 10.0),)))
    shadowed = r.ground_static & ((r.lit_static & 2) == 0)
    lit_ground = r.ground_static & ((r.lit_static & 2) > 0)
    assert shadowed.sum() > 10 and lit_ground.sum() > 1000


def test_photo_texture_is_read_linearised_and_missing_file_raises(tmp_path: Path) -> None:
    img = np.zeros((6, 8, 3), np.uint8)
    img[..., 0] = np.arange(8)[None, :] * 30  # blue channel (OpenCV is BGR)
    img[..., 2] = 200
    path = tmp_path / "frame.png"
    cv2.imwrite(str(path), img)
    scene = world.build_world(WorldSpec(ground="photo", photo=str(path), photo_m_per_px=0.1), 0)
    assert scene.photo.shape == (6, 8, 3)
    red = (200 / 255 + 0.055) / 1.055
    assert scene.photo[0, 0, 0] == pytest.approx(0.03 + 0.62 * red**2.4, rel=1e-5)
    assert scene.photo[0, 0, 2] == pytest.approx(0.03)
    # pixel (3, 2) centre sits at u = 0.35 m, v = -0.25 m
    got = textures.photo(scene.photo, np.array([0.35]), np.array([-0.25]), 0.1)
    assert np.allclose(got[0], scene.photo[2, 3], atol=1e-6)
    missing = tmp_path / "nope.jpg"
    with pytest.raises(InputError, match="nope.jpg"):
        world.build_world(WorldSpec(ground="photo", photo=str(missing)), 0)
    with pytest.raises(InputError, match="photo"):
        world.build_world(WorldSpec(boxes=(BoxSpec((0, 5, 0), (1, 6, 1), "photo"),)), 0)


@pytest.mark.parametrize("ground", GROUNDS)
def test_every_ground_and_material_renders_finite_values_in_0_1(ground: str, tmp_path: Path) -> None:
    path = tmp_path / "photo.png"
    rng = np.random.default_rng(0)
    cv2.imwrite(str(path), rng.integers(0, 256, (40, 60, 3), dtype=np.uint8))
    boxes = tuple(BoxSpec((-3.5 + 1.0 * i, 12.0, 0.0), (-2.7 + 1.0 * i, 12.6, 1.6), m, (0.2, 0.4, 0.7))
                  for i, m in enumerate(MATERIALS))
    scene = world.build_world(WorldSpec(ground=ground, photo=str(path), boxes=boxes), 3)
    r = _renderer(scene, lighting.lighting_from_spec(LightSpec()))
    lin = r.static_linear
    assert np.isfinite(lin).all() and lin.min() >= 0.0 and lin.max() <= 1.0
    alb = r.albedo_static[r.ground_static]
    assert alb.min() >= 0.0 and alb.max() <= 1.0 and alb.std() > 0.005  # textured, not flat


def test_ground_textures_have_their_material_look() -> None:
    rng = np.random.default_rng(1)
    x, y = rng.uniform(-5, 5, 20000), rng.uniform(5, 20, 20000)
    mean = {g: textures.GROUND_TEXTURES[g](x, y, 0).mean(axis=0) for g in ("paving", "asphalt", "gravel", "grass")}
    assert mean["asphalt"].mean() < 0.6 * mean["paving"].mean()
    assert mean["grass"][1] > 1.4 * mean["grass"][0] and mean["grass"][1] > 1.4 * mean["grass"][2]
    s, z = rng.uniform(0, 3, 5000), rng.uniform(0, 2, 5000)
    assert textures.glass(s, z, 0).mean() < 0.12
    blue = textures.metal(s, z, 0, np.tile([0.1, 0.2, 0.6], (5000, 1))).mean(axis=0)
    assert blue[2] > 2 * blue[1] > 2 * blue[0] * 0.9


def test_vehicle_and_bird_move_along_their_paths_at_their_speed() -> None:
    car, bird = build_distractors((
        DistractorSpec("vehicle", path_m=((0.0, 0.0), (10.0, 0.0), (10.0, 5.0)), speed_mps=2.0, start_s=1.0,
                       colour=(0.6, 0.1, 0.1)),
        DistractorSpec("bird", path_m=((0.0, 20.0), (0.0, 30.0)), speed_mps=5.0, height_m=4.0,
                       colour=(0.2, 0.2, 0.2)),
    ), seed=0)

    def car_xy(t):
        c = car.pose(t)
        return ((c.a[:3] + c.b[:3]) / 2).mean(axis=0)

    assert np.allclose(car_xy(0.0)[:2], [0, 0]) and np.allclose(car_xy(1.0)[:2], [0, 0])
    assert np.allclose(car_xy(3.0)[:2], [4, 0])
    assert np.allclose(car_xy(7.0)[:2], [10, 2])  # 12 m along: 2 m up the second leg
    assert np.allclose(car_xy(50.0)[:2], [10, 5])  # parked at the end
    c = car.pose(3.0)
    lo, hi = (c.a - c.r[:, None]).min(axis=0), (c.b + c.r[:, None]).max(axis=0)
    assert np.allclose(hi - lo, [4.2, 1.8, 1.5], atol=0.05) and lo[2] >= -1e-9
    c = car.pose(7.0)  # heading +y on the second leg: long axis along y
    assert np.ptp(np.r_[c.a[:3, 1], c.b[:3, 1]]) > 3.0 and np.ptp(np.r_[c.a[:3, 0], c.b[:3, 0]]) < 1.0
    for t, y in ((0.0, 20.0), (1.0, 25.0), (9.0, 30.0)):
        body = bird.pose(t)
        mid = (body.a[0] + body.b[0]) / 2
        assert np.allclose(mid, [0.0, y, 4.0])
        assert np.linalg.norm(body.b[0] - body.a[0]) == pytest.approx(0.15)
    tips = [bird.pose(t).b[1, 2] for t in np.linspace(0, 0.25, 6)]
    assert np.ptp(tips) > 0.1  # the wings flap
    with pytest.raises(InputError):
        build_distractors((DistractorSpec("vehicle", path_m=((0.0, 0.0),)),), 0)


def test_flag_and_bush_distractors_sway() -> None:
    flag, bush = build_distractors((DistractorSpec("flag", xy_m=(1.0, 9.0)),
                                    DistractorSpec("bush", xy_m=(-1.0, 9.0))), seed=4)
    assert not np.allclose(flag.pose(0.0).b, flag.pose(0.5).b)
    assert not np.allclose(bush.pose(0.0).a, bush.pose(0.5).a)
    assert np.allclose(flag.pose(0.3).a[0], [1.0, 9.0, 2.2])


def _brute_force_coverage(r: CameraRenderer, objects: list[Capsules]) -> list[np.ndarray]:
    """Visible coverage (H, W) per object: every capsule cast over every sample, no culling."""
    caps = Capsules.concat(objects)
    owner = np.concatenate([np.full(o.a.shape[0], j) for j, o in enumerate(objects)])
    d = r.dirs.reshape(-1, 3).astype(np.float64)
    t, i = raycast.capsules(r.origin, d, caps.a, caps.b, caps.r)
    front = t < r.t_static.reshape(-1)
    hk, wk = r.dirs.shape[:2]
    return [r._down(((owner[np.maximum(i, 0)] == j) & front & (i >= 0)).reshape(hk, wk, 1).astype(np.float32))[..., 0]
            for j in range(len(objects))]


def test_crowd_rendering_matches_brute_force_and_separate_renders() -> None:
    r = _renderer(world.courtyard(0), Lighting(), k=2)
    H, W = SIZE[1], SIZE[0]
    eye = r.origin[:2]
    front = np.array([-0.8, 9.5])
    behind = eye + 1.25 * (front - eye)  # on the line of sight, 2.3 m further
    apart = [_figure(-3.3, 7.5), _figure(0.8, 14.0), _figure(3.2, 8.0)]
    objects = [_figure(*front), _figure(*behind), *apart]
    lin, cov, regions = r.render(objects)
    brute = _brute_force_coverage(r, objects)
    for c, b in zip(cov, brute):
        full = np.zeros((H, W), np.float32)
        full[c.y0:c.y0 + c.mask.shape[0], c.x0:c.x0 + c.mask.shape[1]] = c.mask
        assert np.array_equal(full, b)
    assert 0.0 < cov[1].visible_fraction < 0.9 and cov[0].visible_fraction > 0.99  # the second is behind
    # objects whose regions do not overlap: the crowd frame is the sum of the single-object changes
    lin, cov, regions = r.render(apart)
    assert len(regions) == 3
    change = np.zeros_like(lin)
    for j, o in enumerate(apart):
        one, c1, _ = r.render([o])
        change += one - r.static_linear
        assert np.array_equal(c1[0].mask, cov[j].mask) and c1[0].full_area_px == cov[j].full_area_px
    assert np.allclose(lin, r.static_linear + change, atol=1e-6)


def test_person_under_a_lamp_is_lit_and_casts_a_lamp_shadow() -> None:
    lamp = LampSpec((0.5, 10.0, 4.5), 15.0)
    light = Lighting(sun=0.0, ambient=0.01, lamps=(lamp,))
    r = _renderer(world.build_world(WorldSpec(), 0), light, k=2)
    person = _figure(0.0, 10.0, colour=(0.4, 0.4, 0.4))
    lin, cov, _ = r.render([person])
    dark, _, _ = _renderer(world.build_world(WorldSpec(), 0), Lighting(sun=0.0, ambient=0.01), k=2).render([person])
    seen = np.zeros(lin.shape[:2], bool)
    seen[cov[0].y0:cov[0].y0 + cov[0].mask.shape[0], cov[0].x0:cov[0].x0 + cov[0].mask.shape[1]] = cov[0].mask > 0.99
    assert lin[seen].mean() > 5 * dark[seen].mean()  # the lamp lights the person
    ground = ~np.zeros(lin.shape[:2], bool)
    ground[cov[0].y0:cov[0].y0 + cov[0].mask.shape[0], cov[0].x0:cov[0].x0 + cov[0].mask.shape[1]] &= cov[0].mask == 0
    drop = (r.static_linear - lin).sum(axis=2) * ground
    assert drop.min() >= -1e-6  # nothing gets brighter
    assert (drop > 0.5 * r.static_linear.sum(axis=2)).sum() > 10  # a hard shadow on the ground


def test_light_variation_darkens_under_clouds_and_drifts() -> None:
    r = _renderer(world.courtyard(0), Lighting())
    assert not lighting.varies(LightSpec())
    cloud = CloudShadowSpec(y_m=10.0, x0_m=0.0, speed_mps=0.0, radius_m=2.0, strength=0.6)
    spec = LightSpec(clouds=(cloud,))
    assert lighting.varies(spec) and lighting.varies(LightSpec(drift=0.05))
    out = lighting.apply_light_variation(spec, r, r.static_linear, 0.0)
    dist = np.hypot(r.ground_xy[..., 0], r.ground_xy[..., 1] - 10.0)
    centre = (dist < 0.3) & (r.static_fac < 0.5)  # sunlit ground near the cloud's centre
    expected = r.static_linear * (1 - 0.6 * np.exp(-(dist / 2.0) ** 4) * (1 - r.static_fac))[..., None]
    assert np.allclose(out, expected, rtol=1e-5) and centre.any()
    assert np.all(out[centre] < 0.7 * r.static_linear[centre])  # sunlit paving loses 0.6 of its sunlight
    drift = lighting.apply_light_variation(LightSpec(drift=0.1), r, r.static_linear, 4.0)
    assert np.allclose(drift, r.static_linear * lighting.gain(LightSpec(drift=0.1), 4.0))
