"""Command-line values as a user types them: negative coordinates, and what gcp-check shows of a CRS."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from photogrammetry.cli import join_negative_values, main

POINTS = ("id,e,n,h,sigma_xy,sigma_z\nA,673000,7185000,900,0.01,0.02\nB,673020,7185000,900,0.01,0.02\n"
          "C,673000,7185030,901,0.01,0.02\nD,673025,7185020,900,0.01,0.02\n")


def test_negative_origin_is_accepted_as_written(tmp_path: Path, capsys):
    path = tmp_path / "gcp.csv"
    path.write_text(POINTS)
    assert main(["gcp-check", str(path), "--crs", "EPSG:32722", "--origin", "-25.43,-49.27,935"]) == 0
    out = capsys.readouterr().out
    assert "A: -25.4419342, -49.2795549, 900.000 m" in out  # each point's WGS84 position
    assert "area of use of WGS 84 / UTM zone 22S" in out and out.rstrip().endswith("ok")


def test_a_site_outside_the_crs_area_is_said_by_gcp_check(tmp_path: Path, capsys):
    path = tmp_path / "gcp.csv"
    path.write_text(POINTS)
    main(["gcp-check", str(path), "--crs", "EPSG:32622"])  # the southern site read in the north: Greenland
    out = capsys.readouterr().out
    assert "A: 64.7449808, -47.3644338" in out
    assert "area of use of WGS 84 / UTM zone 22N" in out and "4 of 4 OUTSIDE" in out


def test_join_negative_values_only_joins_values_of_long_options():
    assert join_negative_values(["--origin", "-25.6,-49.3,900", "x"]) == ["--origin=-25.6,-49.3,900", "x"]
    assert join_negative_values(["--clock-offset", "-.5"]) == ["--clock-offset=-.5"]
    assert join_negative_values(["--force", "--from", "adjust"]) == ["--force", "--from", "adjust"]
    assert join_negative_values(["--origin=-1,2,3", "-v"]) == ["--origin=-1,2,3", "-v"]


def test_verbose_shows_our_debug_lines_and_not_the_libraries(tmp_path: Path):
    import subprocess
    import sys

    code = ("import logging; from photogrammetry.cli import configure_logging; configure_logging(True); "
            "logging.getLogger('matplotlib.font_manager').debug('font cache'); "
            "logging.getLogger('PIL.PngImagePlugin').debug('STREAM b\\'IHDR\\''); "
            "logging.getLogger('stereotrack.track').debug('frame 12: 3 blobs'); "
            "logging.getLogger('tracking.human.tracker').debug('gate 4.1'); "
            "logging.getLogger('matplotlib').info('kept: info')")
    err = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path,
                         env={"PYTHONPATH": str(Path(__file__).resolve().parents[2])}).stderr
    assert "frame 12: 3 blobs" in err and "gate 4.1" in err and "kept: info" in err
    assert "font cache" not in err and "IHDR" not in err


def test_gcp_check_against_a_gnss_log_names_the_crs_that_fits(tmp_path: Path, capsys):
    from georef.crs import make_transform

    lonlath = np.array([[23.78300, 37.97805, 236.0], [23.78310, 37.97805, 236.0], [23.78300, 37.97815, 236.2],
                        [23.78312, 37.97813, 236.1]])
    egsa = make_transform("EPSG:4979", "EPSG:2100").forward(lonlath)
    path = tmp_path / "gcp.csv"
    path.write_text("id,e,n,h,sigma\n" + "".join(f"P{k},{x:.3f},{y:.3f},{h:.3f},0.01\n"
                                                  for k, (x, y, h) in enumerate(egsa)))
    log = tmp_path / "walk.csv"
    log.write_text("t_s,lat,lon,h\n" + "".join(f"{k},{37.97808 + 1e-6 * k},23.78305,237.8\n" for k in range(20)))
    assert main(["gcp-check", str(path), "--crs", "EPSG:32634", "--log", str(log), "--output-crs", "EPSG:2100"]) == 2
    assert "read as EPSG:2100, the [output] crs" in capsys.readouterr().err
    assert main(["gcp-check", str(path), "--crs", "EPSG:2100", "--log", str(log)]) == 0
