"""``stereotrack triangulate`` from the command line: good input against truth, bad input as one line, exit 2."""

from __future__ import annotations

import csv
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.cameras_io.aniposelib import write_anipose
from photogrammetry.cameras_io.krtd import write_krtd
from photogrammetry.cameras_io.opencv_fs import write_opencv
from photogrammetry.cli import main

sys.path.insert(0, str(Path(__file__).parents[1] / "photogrammetry"))
from _posed_cameras import ring, scene_points  # noqa: E402

CAMS = ring(3)


@pytest.fixture
def job(tmp_path):
    """Three KRTD cameras, 30 points seen by 2-3 of them (0.5 px noise) and one seen by one camera on z = 0."""
    rng = np.random.default_rng(4)
    X = scene_points(30)
    X[-1, 2] = 0.0
    lines = ["point_id,camera,u_px,v_px,sigma_px"]
    for j, x in enumerate(X):
        chosen = [0] if j == len(X) - 1 else rng.choice(3, rng.integers(2, 4), replace=False)
        for c in chosen:
            u, v = CAMS[c].project(x[None])[0] + rng.normal(0, 0.5, 2)
            lines.append(f"P{j},{CAMS[c].name},{float(u)!r},{float(v)!r},0.5")
    (tmp_path / "points.csv").write_text("\n".join(lines) + "\n")
    args = []
    for c in CAMS:
        write_krtd(tmp_path / f"{c.name}.krtd", c)
        args += ["--camera", f"{c.name}={tmp_path / (c.name + '.krtd')}"]
    return tmp_path, args, X


def _read(path):
    with open(path) as handle:
        rows = list(csv.DictReader(line for line in handle if not line.startswith("#")))
    return {r["point_id"]: r for r in rows}


def test_triangulate_good_input_against_truth(job, capsys):
    folder, cams, X = job
    out = folder / "xyz.csv"
    assert main(["triangulate", *cams, "--points", str(folder / "points.csv"), "--out", str(out), "--unit", "m"]) == 0
    text = capsys.readouterr().out
    assert "1 unsolved" in text and "P29 (one view)" in text and "--on-plane" in text
    assert out.read_text().startswith("# stereotrack triangulate: world frame the cameras' common world frame; unit m")
    rows = _read(out)
    assert list(rows) == [f"P{j}" for j in range(30)] and rows["P29"]["x"] == "" and rows["P29"]["n_views"] == "1"
    xyz = np.array([[float(rows[f"P{j}"][k]) for k in "xyz"] for j in range(29)])
    sig = np.array([[float(rows[f"P{j}"]["sigma_" + k]) for k in "xyz"] for j in range(29)])
    z = (xyz - X[:29]) / sig
    assert np.abs(z).max() < 4.5 and 0.3 < np.sqrt(np.mean(z**2)) < 1.6  # errors at the stated σ
    side = json.loads((folder / "xyz.csv.json").read_text())
    assert side["world_unit"] == "m" and side["points"]["P29"] == {"status": "one view"}
    assert np.array(side["points"]["P0"]["cov"]).shape == (3, 3)


def test_triangulate_on_plane_solves_the_one_view_point(job, capsys):
    folder, cams, X = job
    out = folder / "xyz.csv"
    assert main(["triangulate", *cams, "--points", str(folder / "points.csv"), "--out", str(out),
                 "--on-plane", "z=0"]) == 0
    assert "1 on the plane z=0" in capsys.readouterr().out
    row = _read(out)["P29"]
    assert abs(float(row["x"]) - X[29, 0]) < 5 * float(row["sigma_x"]) and float(row["z"]) == 0.0
    assert "unit unstated" in out.read_text().splitlines()[0]


def _fails(args, match, capsys):
    assert main(["triangulate", *args]) == 2
    err = capsys.readouterr().err
    assert match in err and len(err.strip().splitlines()) == 1, err


def test_bad_inputs_one_line_exit_2_nothing_written(job, capsys):
    folder, cams, _ = job
    out = ["--out", str(folder / "o.csv")]
    pts = ["--points", str(folder / "points.csv")]
    _fails(cams[:4] + pts + out, "camera 'cam2' is not given; --camera names are cam0, cam1", capsys)
    (folder / "nosigma.csv").write_text("point_id,camera,u_px,v_px\nA,cam0,1,2\n")
    _fails(cams + ["--points", str(folder / "nosigma.csv")] + out, "no sigma_px column; add one or give --sigma-px",
           capsys)
    (folder / "twice.csv").write_text("point_id,camera,u_px,v_px\nA,cam0,1,2\nA,cam0,3,4\n")
    _fails(cams + ["--points", str(folder / "twice.csv"), "--sigma-px", "1"] + out, "line 3: camera 'cam0' measured "
           "point 'A' already on line 2", capsys)
    (folder / "bad.krtd").write_text("1 2 3\n")
    _fails(["--camera", f"cam0={folder / 'bad.krtd'}"] + cams[2:] + pts + out, "bad.krtd: a KRTD file holds", capsys)
    _fails(cams + pts + out + ["--on-plane", "q=1"], "expected AXIS=VALUE", capsys)
    _fails(["--camera", "cam0"] + cams[2:] + pts + out, "expected NAME=FILE", capsys)
    _fails(cams + pts + out + ["--image-size", "1920"], "expected WIDTHxHEIGHT", capsys)
    _fails(cams + cams[:2] + pts + out, "--camera cam0: given twice", capsys)
    write_anipose(folder / "a.toml", [CAMS[0]], units="mm")
    write_opencv(folder / "b.yml", CAMS[1])  # states world_unit m
    _fails(["--camera", f"cam0={folder / 'a.toml'}", "--camera", f"cam1={folder / 'b.yml'}"] + cams[4:] + pts + out,
           "different units", capsys)
    assert not (folder / "o.csv").exists() and not (folder / "o.csv.json").exists()


def test_module_entry_point_error_is_one_line(job):
    folder, cams, _ = job
    result = subprocess.run([sys.executable, "-m", "photogrammetry", "triangulate", *cams, "--points",
                             str(folder / "missing.csv"), "--out", str(folder / "o.csv")],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2 and "missing.csv: image points file not found" in result.stderr
    assert len(result.stderr.splitlines()) == 1


@pytest.mark.shared_data
def test_thesis_static_grid_from_the_cli(shared_data, tmp_path, capsys):
    """The thesis' 16 cm rig (its calibration saved as our stereo JSON) and its 18 clicked points: the verb gives
    the optimal two-view points (Hartley–Sturm) within 10 % of their σ and the same grid distance errors."""
    from photogrammetry.calibration.interop import read_thesis_camera, read_thesis_stereo
    from photogrammetry.calibration.io_json import save_calibration
    from photogrammetry.triangulation import triangulate_optimal_two_view

    root = shared_data / "thesis_static_grid_16cm"
    cams = [read_thesis_camera(root / "calibration" / f"16-{k}.json", str(k)) for k in (1, 2)]
    stereo = read_thesis_stereo(root / "calibration" / "16stereo.json", *cams)
    save_calibration(tmp_path / "stereo.json", stereo)
    points = json.loads((root / "image_points.json").read_text())
    ids = [f"{g}{i}" for g in ("grid", "wall") for i in sorted(points[g]["points"], key=int)]
    uv = np.array([[points[g]["points"][i][f"camera{k}_px"] for g in ("grid", "wall")
                    for i in sorted(points[g]["points"], key=int)] for k in (1, 2)], dtype=float)
    lines = ["point_id,camera,u_px,v_px"] + [f"{pid},{k + 1},{uv[k, j, 0]},{uv[k, j, 1]}" for j, pid in enumerate(ids)
                                             for k in range(2)]
    (tmp_path / "grid.csv").write_text("\n".join(lines) + "\n")
    cam_args = ["--camera", f"1={tmp_path / 'stereo.json'}", "--camera", f"2={tmp_path / 'stereo.json'}"]
    assert main(["triangulate", *cam_args, "--points", str(tmp_path / "grid.csv"), "--sigma-px", "1",
                 "--out", str(tmp_path / "grid_xyz.csv")]) == 0
    assert "world frame stereo-left; unit m" in (tmp_path / "grid_xyz.csv").read_text().splitlines()[0]
    rows = _read(tmp_path / "grid_xyz.csv")
    X = np.array([[float(rows[p][k]) for k in "xyz"] for p in ids])
    T = [np.eye(4), stereo.T_right_left]
    optimal = triangulate_optimal_two_view([c.camera for c in cams], T, uv)
    sigma = np.array([[float(rows[p]["sigma_" + k]) for k in "xyz"] for p in ids])
    # Hartley–Sturm minimises the error of the undistorted pixels, the verb that of the measured ones: apart by
    # < 1 mm at ~2 m, under 10 % of the stated σ (depth σ ~4 cm at 1 px on a 16 cm base)
    assert np.abs(X - optimal).max() < 1e-3 and np.all(np.abs(X - optimal) < 0.1 * sigma)
    err = [np.linalg.norm(X[a - 1] - X[b - 1]) * 1e3 - d for a, b, d in points["grid"]["true_distances_mm"]["pairs"]]
    err_opt = [np.linalg.norm(optimal[a - 1] - optimal[b - 1]) * 1e3 - d
               for a, b, d in points["grid"]["true_distances_mm"]["pairs"]]
    assert abs(np.mean(np.abs(err)) - np.mean(np.abs(err_opt))) < 0.1  # mm, of a ~20 mm mean error (Table 6.1)
    assert "18 points: 18 from 2+ views" in capsys.readouterr().out
