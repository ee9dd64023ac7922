"""Bad input, end to end through the CLI: one stderr line naming the file (or key) and the fix, exit 2, no
traceback, and every earlier artifact intact (no ``.tmp-*`` folder left behind).

A small scene is rendered once (cached) and run once successfully; each case copies that output folder,
writes a project file whose inputs are the scene's own files (absolute paths: nothing is copied but the
file it breaks; the stages before the broken input stay current, fingerprinted by content, and are
skipped), reruns and checks the artifacts. Most cases are refused by the preflight before any stage. The scene,
the run and the case folder are in ``_bad_input_scene`` and conftest.py; damaged inputs that the job runs
with, and bad input in a real process, in ``test_bad_input_runs``.
"""

from __future__ import annotations

import re
import shutil
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest

from photogrammetry.cli import main
from tests.pipeline._bad_input_scene import (
    RNG_BYTES,
    Job,
    base_project,
    camera_change,
    dump_toml,
    snapshot,
    video_copy,
)

# --- how each case breaks its input -----------------------------------------------------------------------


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
    Case("one-camera-with-stereo-pairs", _del("cameras", "right"), r"\[cameras\] has one",
         r"remove pairs_left / pairs_right or add the second camera"),
    Case("camera-name-typo", lambda job: job.project.__setitem__("cameras", {
        ("lfet" if k == "left" else k): v for k, v in job.project["cameras"].items()}), "gcp_pixels.csv",
         r"camera\(s\) \['left'\] are not in \[cameras\] \(\['lfet', 'right'\]\); rename them"),
    Case("invalid-toml", lambda job: job.args.append("--broken-toml"), "project.toml", r"fix the syntax"),
    Case("relative-path-missing", camera_change("left", "video", "video/nope.avi"), "nope.avi", r"check the path"),
    Case("calibration-glob-empty", camera_change("left", "calibration", "calib/left/*.jpg"), r"\*\.jpg",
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
    Case("corrupt-calibration-file",
         camera_change("left", "calibration", lambda job: str(job.put("left.json", "{oops"))),
         "left.json", r"point \[cameras\.left\] calibration at"),
    # videos
    Case("corrupt-video", camera_change("left", "video", lambda job: str(job.put("left.avi", RNG_BYTES))), "left.avi",
         r"re-encode"),
    Case("empty-video", camera_change("right", "video", lambda job: str(job.put("right.avi", b""))), "right.avi",
         r"re-export"),
    Case("video-is-a-folder", camera_change("left", "video", _folder_as_video),
         "v.avi", r"expected a video file"),
    Case("frame-rate-disagrees-with-timestamps",
         camera_change("right", "video", lambda job: video_copy(job, "right", slice(None), 5.0)), "timestamps.csv",
         r"belongs to that video", reruns=("track",)),
    Case("video-too-short-to-track",
         camera_change("left", "video", lambda job: str(job.put("left.avi", _half(job.scene / "video" / "left.avi")))),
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
