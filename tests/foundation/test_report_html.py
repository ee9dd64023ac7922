"""The HTML report loads offline in headless Chromium with every section and figure, no console errors."""

from __future__ import annotations

import io
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pytest  # noqa: E402

from photogrammetry.errors import InputError  # noqa: E402
from photogrammetry.report_html import Figure, Section, Table, Text, render_html  # noqa: E402


def png() -> bytes:
    fig, ax = plt.subplots(figsize=(3, 2))
    ax.plot([0, 1, 2], [0, 1, 4])
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    plt.close(fig)
    return buf.getvalue()


def sample_sections() -> list[Section]:
    return [
        Section(
            "calibration", "Calibration", [Table("Table 1", ["camera", "c (mm)"], [["left", 5.79], ["right", 5.73]])]
        ),
        Section("map", "Map", [Figure("Plan view", png()), Text("Positions <in> ENU & WGS84")]),
        Section("rtk", "RTK comparison", [Table("errors", ["stat", "value (m)"], [["rmse", float("nan")]])]),
    ]


def test_render_escapes_text_and_embeds_figures():
    page = render_html("Report", "demo", sample_sections())
    assert "Positions &lt;in&gt; ENU &amp; WGS84" in page
    assert page.count("data:image/png;base64,") == 1
    assert 'data-figures="1"' in page and "http" not in page.replace("http-equiv", "")


def test_bad_content_is_rejected():
    with pytest.raises(InputError, match="cells"):
        Table("t", ["a", "b"], [[1]])
    with pytest.raises(InputError, match="PNG"):
        Figure("f", b"GIF89a")
    with pytest.raises(InputError, match="unique"):
        render_html("r", "", [Section("a", "A"), Section("a", "B")])


def test_report_loads_in_headless_chromium(tmp_path: Path, chromium):
    path = tmp_path / "report.html"
    path.write_text(render_html("Report", "demo", sample_sections()))
    dom, console = chromium(path)
    assert console == []
    assert 'data-ready="1"' in dom
    assert re.search(r'data-figures-decoded="(\d+)"', dom).group(1) == "1"
    for anchor in ("calibration", "map", "rtk"):
        assert f'id="{anchor}"' in dom


def test_browser_check_catches_console_errors(tmp_path: Path, chromium):
    path = tmp_path / "broken.html"
    path.write_text("<html><head><script>missingFunction()</script></head><body></body></html>")
    _, console = chromium(path)
    assert any("Uncaught" in line for line in console)


def test_the_report_prints_without_cutting_tables_and_leads_with_what_to_read_first():
    from photogrammetry.report_html import Section, Table, Text, render_html

    page = render_html("t", "s", [Section("attention", "Read this first", [Text("sigma0 = 4.13 fails")]),
                                  Section("calibration", "Calibration", [Table("c", ["a"], [[1]])])])
    assert "@media print" in page and "tr,figure,caption{break-inside:avoid}" in page
    assert ".scroll{max-height:none;overflow:visible}" in page  # a long table prints whole, not its scroll box
    assert page.index('id="attention"') < page.index('id="calibration"')
