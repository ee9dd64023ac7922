"""Bad input, end to end through the CLI: one stderr line naming the file (or key) and the fix, exit 2, no
traceback, and every earlier artifact intact (no ``.tmp-*`` folder left behind).

A small scene is rendered once (cached) and run once successfully; each case copies that output folder,
writes a project file whose inputs are the scene's own files (absolute paths: nothing is copied but the
file it breaks; the stages before the broken input stay current, fingerprinted by content, and are
skipped), reruns and checks the artifacts. Most cases are refused by the preflight before any stage.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np
import pytest

from photogrammetry.cli import main
from photogrammetry.scene import cached_render

PATH_KEYS = ("output", "video", "calibration", "pairs_left", "pairs_right", "timestamps", "points", "marks", "log")
REPO = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def scene() -> Path:
    return Path(cached_render("paper-track2", 1, 5.0, supersample=1, size=(640, 480)).root).resolve()


def base_project(scene: Path) -> dict:
    """The scene's project table with every path absolute (and views without a detectable board skipped)."""
    data = tomllib.loads((scene / "project.toml").read_text())

    def resolve(table: dict) -> None:
        for key, value in table.items():
            if isinstance(value, dict):
                resolve(value)
            elif key in PATH_KEYS and isinstance(value, str):
                table[key] = str(scene / value)

    resolve(data)
    data["board"]["skip_missing"] = True
    return data


def dump_toml(data: dict) -> str:
    lines: list[str] = []

    def emit(header: str, table: dict) -> None:
        scalars = {k: v for k, v in table.items() if not isinstance(v, dict)}
        if scalars or not any(isinstance(v, dict) for v in table.values()):
            lines.append(f"[{header}]")
            lines.extend(f"{k} = {json.dumps(v)}" for k, v in scalars.items())
        for k, v in table.items():
            if isinstance(v, dict):
                emit(f"{header}.{k}", v)

    for key, table in data.items():
        emit(key, table)
    return "\n".join(lines) + "\n"


@pytest.fixture(scope="module")
def good(scene: Path, tmp_path_factory) -> Path:
    """An output folder of a successful run of the scene."""
    folder = tmp_path_factory.mktemp("good")
    project = folder / "project.toml"
    project.write_text(dump_toml(base_project(scene)))
    assert main(["run", str(project), "--out", str(folder / "out")]) == 0
    return folder / "out"


def snapshot(out: Path) -> dict[str, str]:
    """SHA-256 of every file in ``out`` (the appended log file aside)."""
    return {str(p.relative_to(out)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(out.rglob("*")) if p.is_file() and p.name != "stereotrack.log"}


# --- how each case breaks its input -----------------------------------------------------------------------


@dataclass
class Job:
    """One case's folder, project table and run arguments, as the breaking function leaves them."""

    scene: Path
    folder: Path
    project: dict
    out: Path
    args: list[str]

    def put(self, rel: str, data: bytes | str) -> Path:
        path = self.folder / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(data.encode() if isinstance(data, str) else data)
        return path

    def scene_text(self, rel: str) -> str:
        return (self.scene / rel).read_text()

    def edit(self, rel: str, change: Callable[[str], str]) -> str:
        """Write a changed copy of the scene file ``rel`` into the case folder; returns its path."""
        return str(self.put(rel, change(self.scene_text(rel))))

    def rows(self, rel: str, keep: Callable[[list[str]], list[str] | None]) -> str:
        """Copy of a CSV with each data row mapped through ``keep`` (None drops it)."""
        out = []
        header_seen = False
        for line in self.scene_text(rel).splitlines():
            if line.startswith("#") or not header_seen:
                header_seen = header_seen or not line.startswith("#")
                out.append(line)
                continue
            row = keep(line.split(","))
            if row is not None:
                out.append(",".join(row))
        return str(self.put(rel, "\n".join(out) + "\n"))


RNG_BYTES = np.random.default_rng(8).integers(0, 256, 200_000, dtype=np.uint8).tobytes()


def _video_copy(job: Job, camera: str, frames: slice, fps: float) -> str:
    """Re-encode ``frames`` of the scene's video of ``camera`` at ``fps`` into the case folder."""
    src = cv2.VideoCapture(str(job.scene / "video" / f"{camera}.avi"))
    images = []
    while True:
        ok, img = src.read()
        if not ok:
            break
        images.append(img)
    src.release()
    path = job.folder / "video" / f"{camera}.avi"
    path.parent.mkdir(parents=True, exist_ok=True)
    h, w = images[0].shape[:2]
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), fps, (w, h))
    for img in images[frames]:
        writer.write(img)
    writer.release()
    return str(path)


def _partial_glob(job: Job, pattern_key: str, drop: int) -> None:
    """Copy the stereo images matched by ``[stereo] pattern_key`` into the case folder but the last ``drop``."""
    pattern = job.project["stereo"][pattern_key]
    files = sorted(Path(pattern).parent.glob(Path(pattern).name))[:-drop]
    for f in files:
        job.put(f"stereo/{f.name}", f.read_bytes())
    job.project["stereo"][pattern_key] = str(job.folder / "stereo" / Path(pattern).name)


def _calib_copy(job: Job, camera: str, replace: dict[str, bytes]) -> str:
    src = Path(job.project["cameras"][camera]["calibration"])
    for f in sorted(src.parent.glob(src.name)):
        job.put(f"calib/{f.name}", replace.get(f.name, f.read_bytes()))
    job.project["cameras"][camera]["calibration"] = str(job.folder / "calib" / src.name)
    return str(job.folder / "calib")


def _collinear(row: list[str]) -> list[str]:
    k = int(row[0][1:])  # T01, T02, ...: spread along one line of latitude
    return [row[0], "37.97810000000", f"{23.78300000000 + 1e-5 * k:.11f}", "236.0", *row[4:]]


def _set(section: str, key: str, value) -> Callable[[Job], None]:
    def change(job: Job) -> None:
        job.project.setdefault(section, {})[key] = value
    return change


def _camera(camera: str, key: str, value) -> Callable[[Job], None]:
    def change(job: Job) -> None:
        job.project["cameras"][camera][key] = value(job) if callable(value) else value
    return change


def _del(section: str, key: str | None = None) -> Callable[[Job], None]:
    def change(job: Job) -> None:
        if key is None:
            job.project.pop(section)
        else:
            job.project[section].pop(key)
    return change


def _swap_pairs(job: Job) -> None:
    st = job.project["stereo"]
    st["pairs_left"], st["pairs_right"] = st["pairs_right"], st["pairs_left"]


def _swap_videos(job: Job) -> None:
    cams = job.project["cameras"]
    cams["left"]["video"], cams["right"]["video"] = cams["right"]["video"], cams["left"]["video"]


def _folder_as_video(job: Job) -> str:
    (job.folder / "v.avi").mkdir()
    return str(job.folder / "v.avi")


def _input(section: str, key: str, make: Callable[[Job], str]) -> Callable[[Job], None]:
    def change(job: Job) -> None:
        job.project[section][key] = make(job)
    return change


@dataclass(frozen=True)
class Case:
    id: str
    breaks: Callable[[Job], None]
    names: str  # a regex for what the error line must name (a file name or a key), case-insensitive
    fix: str  # a regex the error line must match: how to fix it
    slow: bool = False
    xfail: str | None = None  # the owner and the exact problem, while the fix is theirs
    reruns: tuple[str, ...] = ()  # stages rebuilt (successfully, from the changed input) before the failing one


def _swap_one(row: list[str]) -> list[str]:
    return [row[0], row[2], row[1], *row[3:]] if row[0] == "T04" else row


def _half(path: Path) -> bytes:
    data = path.read_bytes()
    return data[: len(data) // 2]


def _two_points(job: Job) -> None:
    def keep(r: list[str]) -> list[str] | None:
        return r if r[0] in ("T01", "T02") else None
    job.project["control"]["points"] = job.rows("gcp/gcp_wgs84.csv", keep)
    job.project["control"]["marks"] = job.rows("gcp/gcp_pixels.csv", keep)


def _greek_grid_as(crs: str) -> Callable[[Job], None]:
    def change(job: Job) -> None:
        job.project["control"]["points"] = str(job.scene / "gcp" / "gcp_egsa87.csv")
        job.project["control"]["crs"] = crs
    return change


def _projected_as(true_crs: str, declared: str) -> Callable[[Job], None]:
    """The control points converted to ``true_crs`` (E, N, h) but declared as ``declared``."""
    def change(job: Job) -> None:
        from georef.crs import make_transform

        lines = [r for r in job.scene_text("gcp/gcp_wgs84.csv").splitlines() if r and not r.startswith("#")]
        rows = [r.split(",") for r in lines[1:]]
        enh = make_transform("EPSG:4979", true_crs).forward(np.array([[float(r[2]), float(r[1]), float(r[3])]
                                                                      for r in rows]))
        text = "id,e,n,h,sigma_xy,sigma_z,role\n" + "".join(
            f"{r[0]},{x:.4f},{y:.4f},{h:.4f},{','.join(r[4:])}\n" for r, (x, y, h) in zip(rows, enh))
        job.project["control"]["points"] = str(job.put("gcp/gcp_utm.csv", text))
        job.project["control"]["crs"] = declared
    return change


def _nmea_checksum(body: str) -> str:
    value = 0
    for ch in body:
        value ^= ord(ch)
    return f"{value:02X}"


def _nmea_moved(job: Job, dlat_deg: float) -> str:
    """The scene's NMEA log with every position ``dlat_deg`` further north (checksums recomputed)."""
    out = []
    for line in job.scene_text("rtk/rtk.nmea").splitlines():
        body = line[1:].split("*")[0]
        f = body.split(",")
        k = 2 if f[0].endswith("GGA") else 3 if f[0].endswith("RMC") else None
        if k is not None and f[k]:
            f[k] = f"{int(f[k][:2]) + int(dlat_deg):02d}{f[k][2:]}"
        body = ",".join(f)
        out.append(f"${body}*{_nmea_checksum(body)}")
    return str(job.put("rtk/rtk.nmea", "\n".join(out) + "\n"))


def _gpx_loggers(job: Job) -> str:
    pts = "".join(f'<trkpt lat="37.9781" lon="23.7830"><ele>237.8</ele><time>2014-06-12T10:00:0{k}Z</time></trkpt>'
                  for k in range(5))
    tracks = "".join(f"<trk><name>{n}</name><trkseg>{pts}</trkseg></trk>" for n in ("G301", "G302", "G303"))
    return str(job.put("rtk/walk.gpx", '<?xml version="1.0"?><gpx version="1.1" creator="t" '
                                       f'xmlns="http://www.topografix.com/GPX/1/1">{tracks}</gpx>'))


def _semicolon_decimal_comma(text: str) -> str:
    lines = [line for line in text.splitlines() if not line.startswith("#")]
    return "\n".join(line.replace(",", ";").replace(".", ",") for line in lines) + "\n"


def _orthometric(row: list[str]) -> list[str]:
    """The height as a levelling survey gives it: 36 m (the scene's geoid separation) below the ellipsoidal."""
    return [*row[:3], f"{float(row[3]) - 36.0:.5f}", *row[4:]]


def _nan_control(row: list[str]) -> list[str]:
    return [row[0], "nan", *row[2:]] if row[0] == "T02" else row


CASES = [
    # project file
    Case("unknown-key", _set("project", "colour", "red"), "colour", r"expected one of"),
    Case("wrong-type", _set("tracking", "min_area_px", "big"), "min_area_px", r"must be a number"),
    Case("wrong-choice", _set("adjustment", "mode", "fast"), r"\[adjustment\] mode", r"expected one of"),
    Case("missing-section", _del("board"), r"\[board\]", r"add it"),
    Case("missing-key", _del("control", "marks"), "marks", r"add it"),
    Case("one-camera", _del("cameras", "right"), r"\[cameras\]", r"add a \[cameras\."),
    Case("camera-name-typo", lambda job: job.project.__setitem__("cameras", {
        ("lfet" if k == "left" else k): v for k, v in job.project["cameras"].items()}), "gcp_pixels.csv",
         r"camera\(s\) \['left'\] are not in \[cameras\] \(\['lfet', 'right'\]\); rename them"),
    Case("invalid-toml", lambda job: job.args.append("--broken-toml"), "project.toml", r"fix the syntax"),
    Case("relative-path-missing", _camera("left", "video", "video/nope.avi"), "nope.avi", r"check the path"),
    Case("calibration-glob-empty", _camera("left", "calibration", "calib/left/*.jpg"), r"\*\.jpg",
         r"check the folder"),
    Case("stereo-pair-counts", lambda job: _partial_glob(job, "pairs_right", 2), "pairs_right",
         r"same number"),
    Case("unwritable-output", lambda job: job.args.append("--out-under-file"), "not-a-folder",
         r"choose a writable"),
    Case("from-before-earlier-stages", lambda job: job.args.append("--from-fresh"), "fresh",
         r"stage 'calibrate' .*run without --from first"),
    Case("project-file-missing", lambda job: job.args.append("--missing-project"), "nope.toml",
         r"stereotrack init"),
    # calibration
    Case("corrupt-calibration-image", lambda job: _calib_copy(job, "left", {"left_03.png": RNG_BYTES[:5000]}),
         "left_03.png", r"remove it"),
    Case("empty-calibration-image", lambda job: _calib_copy(job, "left", {"left_05.png": b""}), "left_05.png",
         r"remove it"),
    Case("malformed-board-spec", _set("board", "spec", "chessboard:13by9:50mm"), r"\[board\] spec", r"e\.g\."),
    Case("board-square-without-unit", _set("board", "spec", "chessboard:13x9:0.05"), r"\[board\] spec",
         r"has no unit; write it with mm, cm or m"),
    Case("wrong-board-size", _set("board", "spec", "chessboard:15x11:50mm"), r"\[board\] spec",
         r"check", slow=True),
    Case("corrupt-calibration-file", _camera("left", "calibration", lambda job: str(job.put("left.json", "{oops"))),
         "left.json", r"point \[cameras\.left\] calibration at"),
    # videos
    Case("corrupt-video", _camera("left", "video", lambda job: str(job.put("left.avi", RNG_BYTES))), "left.avi",
         r"re-encode"),
    Case("empty-video", _camera("right", "video", lambda job: str(job.put("right.avi", b""))), "right.avi",
         r"re-export"),
    Case("video-is-a-folder", _camera("left", "video", _folder_as_video),
         "v.avi", r"expected a video file"),
    Case("frame-rate-disagrees-with-timestamps",
         _camera("right", "video", lambda job: _video_copy(job, "right", slice(None), 5.0)), "timestamps.csv",
         r"belongs to that video", reruns=("track",)),
    Case("video-too-short-to-track",
         _camera("left", "video", lambda job: str(job.put("left.avi", _half(job.scene / "video" / "left.avi")))),
         "trajectory_local.csv", r"check that the videos overlap", reruns=("track", "observe", "adjust")),
    Case("stereo-pairs-swapped", lambda job: _swap_pairs(job), "project.toml",
         r"look swapped \(or the \[stereo\] pairs_left/pairs_right\)", reruns=("calibrate",)),
    Case("left-right-videos-swapped", lambda job: _swap_videos(job), "project.toml",
         r"videos look swapped.*exchange the video paths of \[cameras.left\] and \[cameras.right\]",
         reruns=("track",)),
    # timestamps
    Case("timestamps-missing-frames",
         _input("stereo", "timestamps", lambda job: job.rows("video/timestamps.csv",
                                                             lambda r: r if int(r[0]) < 30 else None)),
         "timestamps.csv", r"must list every frame"),
    Case("timestamps-not-increasing",
         _input("stereo", "timestamps", lambda job: job.rows("video/timestamps.csv",
                                                             lambda r: [r[0], "0.5", r[2]] if r[0] == "7" else r)),
         "timestamps.csv", r"fix or remove those rows"),
    Case("timestamps-not-a-number",
         _input("stereo", "timestamps", lambda job: job.rows("video/timestamps.csv",
                                                             lambda r: [r[0], "soon", r[2]] if r[0] == "3" else r)),
         "timestamps.csv", r"expected an integer frame"),
    # control points and their marks
    Case("unknown-crs", _set("control", "crs", "EPSG:999999"), r"\[control\] crs", r"give an EPSG code"),
    Case("swapped-lat-lon-one-point",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv", _swap_one)), "gcp_wgs84.csv",
         r"look swapped"),
    Case("swapped-lat-lon-columns",
         _input("control", "points", lambda job: job.edit("gcp/gcp_wgs84.csv",
                                                         lambda t: t.replace("id,lat,lon", "id,lon,lat"))),
         "gcp_wgs84.csv", r"lat/lon (\(E/N\) )?columns (are )?swapped"),
    Case("control-role-invalid",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv",
                                                         lambda r: [*r[:-1], "maybe"] if r[0] == "T02" else r)),
         "gcp_wgs84.csv", r"role must be control or check"),
    Case("two-control-points", _two_points, "gcp_wgs84.csv", r"at least 3 needed"),
    Case("collinear-control-points",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv", _collinear)), "gcp_wgs84.csv",
         r"add points off it"),
    Case("marks-of-unknown-points",
         _input("control", "marks", lambda job: job.rows("gcp/gcp_pixels.csv",
                                                        lambda r: ["X99", *r[1:]] if r[0] == "T02" else r)),
         "gcp_pixels.csv", r"fix the ids"),
    Case("marks-of-unknown-camera",
         _input("control", "marks", lambda job: job.rows("gcp/gcp_pixels.csv",
                                                        lambda r: [r[0], "middle", *r[2:]] if r[0] == "T03" else r)),
         "gcp_pixels.csv", r"not in \[cameras\]"),
    Case("nan-in-control-coordinates",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv", _nan_control)), "gcp_wgs84.csv",
         r"expected a finite number"),
    Case("nan-in-marks",
         _input("control", "marks", lambda job: job.rows("gcp/gcp_pixels.csv",
                                                        lambda r: [*r[:2], "nan", *r[3:]] if r[0] == "T01" else r)),
         "gcp_pixels.csv", r"expected a finite number"),
    Case("marks-without-camera-column",
         _input("control", "marks", lambda job: job.edit("gcp/gcp_pixels.csv",
                                                        lambda t: t.replace("id,camera,", "id,cam_name,", 1))),
         "gcp_pixels.csv", r"expected one of"),
    Case("control-points-header-only",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv", lambda r: None)), "gcp_wgs84.csv",
         r"no control points"),
    # GNSS log and output CRS
    Case("empty-gnss-log", _input("gnss", "log", lambda job: str(job.put("rtk/rtk.nmea", ""))), "rtk.nmea",
         r"\[gnss\] log"),
    Case("binary-gnss-log", _input("gnss", "log", lambda job: str(job.put("rtk/rtk.nmea", RNG_BYTES[:20000]))),
         "rtk.nmea", r"\[gnss\] log"),
    Case("malformed-nmea",
         _input("gnss", "log", lambda job: str(job.put("rtk/rtk.nmea", "$GPGGA,1000,garbage*00\n" * 50))),
         "rtk.nmea", r"\[gnss\] log"),
    Case("bad-video-start-time", _set("gnss", "video_start_utc", "yesterday"), "video_start_utc", r"ISO time"),
    Case("unknown-output-crs", _set("output", "crs", "EPSG:999999"), r"\[output\] crs", r"give an EPSG code"),
    Case("site-outside-output-crs", _set("output", "crs", "EPSG:32633"), "gcp_wgs84.csv", r"is a CRS wrong"),
    # the control points against the GNSS log (preflight: refused before the tracking)
    Case("greek-grid-declared-as-utm-34n", _greek_grid_as("EPSG:32634"), "gcp_egsa87.csv",
         r"read as EPSG:2100.*is \[control\] crs EPSG:32634 wrong"),
    Case("utm-zone-off-by-one", _projected_as("EPSG:32634", "EPSG:32635"), "gcp_utm.csv",
         r"read as EPSG:32634, UTM zone 34N \(the zone next to the declared one\)"),
    Case("utm-wrong-hemisphere", _projected_as("EPSG:32634", "EPSG:32734"), "gcp_utm.csv",
         r"read as EPSG:32634, UTM zone 34N \(the other hemisphere\)"),
    Case("gnss-log-of-another-site", _input("gnss", "log", lambda job: _nmea_moved(job, 1.0)), "rtk.nmea",
         r"recorded 111\.\d km from the control points.*a log of another place or day"),
    Case("gpx-of-several-loggers-without-track", _input("gnss", "log", lambda job: _gpx_loggers(job)), "walk.gpx",
         r"3 GPX tracks .*choose one with --gpx-track NAME \(\[gnss\] gpx_track\)"),
    Case("gpx-track-unknown", lambda job: (_input("gnss", "log", _gpx_loggers)(job),
                                          _set("gnss", "gpx_track", "G9")(job)), "walk.gpx",
         r"no GPX track 'G9'; the tracks are \['G301', 'G302', 'G303'\]"),
    Case("gpx-track-for-an-nmea-log", _set("gnss", "gpx_track", "G301"), "rtk.nmea", r"not GPX"),
    Case("control-points-without-sigma",
         _input("control", "points", lambda job: job.edit("gcp/gcp_wgs84.csv", lambda t: t.replace(
             "sigma_xy,sigma_z", "sxy,sz", 1))), "gcp_wgs84.csv",
         r"no sigma column; add 'sigma' or 'sigma_xy,sigma_z'"),
    Case("control-point-id-twice",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv",
                                                         lambda r: ["T01", *r[1:]] if r[0] == "T02" else r)),
         "gcp_wgs84.csv", r"used more than once: T01"),
    Case("decimal-comma-in-a-semicolon-file",
         _input("control", "points", lambda job: job.edit("gcp/gcp_wgs84.csv", _semicolon_decimal_comma)),
         "gcp_wgs84.csv", r"a decimal comma\? write"),
    Case("timestamps-without-a-camera-column",
         _input("stereo", "timestamps", lambda job: job.edit("video/timestamps.csv",
                                                            lambda t: t.replace("t_right", "t_cam2", 1))),
         "timestamps.csv", r"needs a header with 'frame' and 't_right'"),
    Case("charuco-unknown-dictionary", _set("board", "spec", "charuco:5x7:40mm:30mm:DICT_NOPE"), r"\[board\] spec",
         r"unknown ArUco"),
    Case("unknown-gnss-key", _set("gnss", "clok_offset_s", 3.0), "clok_offset_s", r"expected one of"),
    Case("clock-offset-not-a-number", _set("gnss", "clock_offset_s", "12 s"), "clock_offset_s", r"must be a number"),
    Case("scale-by-sigma0-not-a-bool", _set("adjustment", "scale_by_sigma0", "yes"), "scale_by_sigma0",
         r"true or false"),
    Case("orthometric-heights-declared-ellipsoidal",
         _input("control", "points", lambda job: job.rows("gcp/gcp_wgs84.csv", _orthometric)), "gcp_wgs84.csv",
         r"look orthometric.*convert them"),
]


def run_case(case: Case, scene: Path, good: Path, folder: Path, capsys) -> str:
    out = folder / "out"
    shutil.copytree(good, out)
    job = Job(scene, folder, base_project(scene), out, [])
    case.breaks(job)
    project = folder / "project.toml"
    project.write_text(dump_toml(job.project))
    argv = ["run", str(project), "--out", str(out)]
    if "--broken-toml" in job.args:
        project.write_text(dump_toml(job.project).replace("[board]", "[board", 1))
    if "--out-under-file" in job.args:
        (folder / "not-a-folder").write_text("a regular file")
        argv[-1] = str(folder / "not-a-folder" / "out")
    if "--missing-project" in job.args:
        argv[1] = str(folder / "nope.toml")
    if "--from-fresh" in job.args:
        argv = ["run", str(project), "--out", str(folder / "fresh"), "--from", "adjust"]
    before = snapshot(out)
    capsys.readouterr()
    rc = main(argv)
    err = capsys.readouterr().err
    lines = err.splitlines()
    assert rc == 2, err
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith("stereotrack: error: ") and "Traceback" not in err
    assert re.search(case.names, line, re.I), line
    assert re.search(case.fix, line), line
    after = snapshot(out)
    for stage in case.reruns:  # rebuilt from the changed input: complete, with a new record
        assert (out / stage / "stage.json").is_file() and after[f"{stage}/stage.json"] != before[f"{stage}/stage.json"]
    kept = {k: v for k, v in before.items() if k.split("/")[0] not in case.reruns}
    assert {k: v for k, v in after.items() if k.split("/")[0] not in case.reruns} == kept, "finished artifacts changed"
    assert not [p.name for p in out.iterdir() if p.name.startswith(".tmp-")]
    return line


def _marks(case: Case) -> list:
    marks = [pytest.mark.slow] if case.slow else []
    return marks + ([pytest.mark.xfail(strict=True, reason=case.xfail)] if case.xfail else [])


@pytest.mark.parametrize("case", [pytest.param(c, id=c.id, marks=_marks(c)) for c in CASES])
def test_bad_input_is_one_line_exit_2_and_keeps_artifacts(case: Case, scene, good, tmp_path, capsys):
    run_case(case, scene, good, tmp_path, capsys)


def test_the_matrix_has_at_least_60_cases_and_50_fast_ones():
    assert len(CASES) >= 60 and sum(not c.slow and not c.xfail for c in CASES) >= 50


# --- decided behaviour: damaged or unequal videos are used up to where they hold ----------------------------


def _run_ok(scene: Path, good: Path, folder: Path, change: Callable[[Job], None]) -> Path:
    out = folder / "out"
    shutil.copytree(good, out)
    job = Job(scene, folder, base_project(scene), out, [])
    change(job)
    (folder / "project.toml").write_text(dump_toml(job.project))
    assert main(["run", str(folder / "project.toml"), "--out", str(out)]) == 0
    return out


@pytest.mark.slow
def test_truncated_video_keeps_the_frames_before_the_damage_and_reports_it(scene, good, tmp_path, caplog):
    """A recording cut short (camera crash, full card; here at 80 %) is used up to the damage: the job runs
    (exit 0), the track stage records where decoding stopped, a warning names the file, no later frame is used."""
    data = (scene / "video" / "left.avi").read_bytes()
    out = _run_ok(scene, good, tmp_path, _camera("left", "video",
                                                 lambda job: str(job.put("left.avi", data[: len(data) * 4 // 5]))))
    info = json.loads((out / "track" / "video_left.json").read_text())
    assert info["truncated"] and 0 < info["frames"] < 50 and "stopped at frame" in info["damage"]
    frames = [int(line.split(",")[0]) for line in (out / "track" / "tracks_left.csv").read_text().splitlines()
              if line and line[0].isdigit()]
    assert frames and max(frames) < info["frames"]
    assert any("left.avi" in r.getMessage() and "damaged" in r.getMessage() for r in caplog.records
               if r.levelname == "WARNING")
    assert (out / "georef" / "trajectory.csv").is_file()


@pytest.mark.slow
def test_videos_of_different_lengths_are_paired_by_time(scene, good, tmp_path, caplog):
    """One camera stopped early: its frames still pair with the other's by time; a warning says so."""
    out = _run_ok(scene, good, tmp_path, _camera("right", "video",
                                                 lambda job: _video_copy(job, "right", slice(0, 30), 10.0)))
    frames = {cam: json.loads((out / "track" / f"video_{cam}.json").read_text())["frames"] for cam in ("left", "right")}
    assert frames == {"left": 50, "right": 30}
    assert any("different frame counts" in r.getMessage() for r in caplog.records if r.levelname == "WARNING")
    assert (out / "georef" / "trajectory.csv").is_file()


# --- as a user runs it: a real process ----------------------------------------------------------------------

_CLI = """
import resource, signal, sys
limit = int(sys.argv[1])
if limit:
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # over the limit a write fails with EFBIG, like a full disk
    resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))
from photogrammetry.cli import main
sys.exit(main(sys.argv[2:]))
"""


def _cli(argv: list[str], fsize_limit: int = 0) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONDONTWRITEBYTECODE": "1"}
    return subprocess.run([sys.executable, "-c", _CLI, str(fsize_limit), *argv], cwd=REPO, env=env,
                          capture_output=True, text=True, timeout=300)


def _error_line(proc: subprocess.CompletedProcess) -> str:
    """The one error line of a failed run (log lines before it are INFO/WARNING records)."""
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr and "Logging error" not in proc.stderr, proc.stderr
    errors = [line for line in proc.stderr.splitlines() if line.startswith("stereotrack: error: ")]
    assert len(errors) == 1 and proc.stderr.splitlines()[-1] == errors[0], proc.stderr
    return errors[0]


def test_corrupt_video_in_a_real_process(scene, good, tmp_path):
    out = tmp_path / "out"
    shutil.copytree(good, out)
    job = Job(scene, tmp_path, base_project(scene), out, [])
    job.project["cameras"]["right"]["video"] = str(job.put("right.avi", RNG_BYTES))
    (tmp_path / "project.toml").write_text(dump_toml(job.project))
    before = snapshot(out)
    line = _error_line(_cli(["run", str(tmp_path / "project.toml"), "--out", str(out)]))
    assert "right.avi" in line and "re-encode" in line
    assert snapshot(out) == before and not list(out.glob(".tmp-*"))


def test_disk_full_while_writing_a_stage(scene, good, tmp_path):
    """The report (about 0.5 MB) hits a 200 kB file-size limit: one line, the stage is not published,
    every finished stage is kept, and the rerun without the limit completes it."""
    out = tmp_path / "out"
    shutil.copytree(good, out)
    shutil.rmtree(out / "report")
    (out / "stereotrack.log").write_text("")
    (tmp_path / "project.toml").write_text(dump_toml(base_project(scene)))
    before = snapshot(out)
    argv = ["run", str(tmp_path / "project.toml"), "--out", str(out)]
    line = _error_line(_cli(argv, fsize_limit=200_000))
    assert str(out) in line and "'report'" in line and "free disk space" in line
    assert snapshot(out) == before and not (out / "report").exists() and not list(out.glob(".tmp-*"))
    assert main(argv) == 0 and (out / "report" / "report.html").is_file()
