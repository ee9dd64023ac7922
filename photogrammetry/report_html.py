"""A self-contained HTML report: sections of text, tables and figures, no network, no external files.

Figures are PNG bytes embedded as data URIs; the style sheet is inline; a few lines of inline script
only mark the page as loaded (``data-ready``) and count decoded figures so browser tests can check them.
The content is plain values — the pipeline decides what goes in; this module only lays it out.
"""

from __future__ import annotations

import base64
import html
import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from photogrammetry.errors import InputError


@dataclass(frozen=True)
class Table:
    """A table: ``columns`` headers (units in the header text), ``rows`` of cells (numbers or text)."""

    caption: str
    columns: Sequence[str]
    rows: Sequence[Sequence[object]]
    digits: int = 4  # significant digits for floats

    def __post_init__(self) -> None:
        for i, row in enumerate(self.rows):
            if len(row) != len(self.columns):
                raise InputError(
                    f"table {self.caption!r}: row {i} has {len(row)} cells for {len(self.columns)} columns"
                )


@dataclass(frozen=True)
class Figure:
    """A PNG figure (bytes) with a caption."""

    caption: str
    png: bytes

    def __post_init__(self) -> None:
        if not self.png.startswith(b"\x89PNG"):
            raise InputError(f"figure {self.caption!r}: expected PNG bytes")


@dataclass(frozen=True)
class Text:
    """A paragraph of plain text (escaped)."""

    body: str


@dataclass(frozen=True)
class Section:
    """A titled section; ``anchor`` is its HTML id (letters, digits, dashes)."""

    anchor: str
    title: str
    blocks: Sequence[Table | Figure | Text] = field(default_factory=tuple)


_CSS = """
body{font:15px/1.45 system-ui,-apple-system,Segoe UI,Roboto,sans-serif;margin:0;color:#1d2329;background:#f7f8fa}
header{background:#233142;color:#fff;padding:18px 28px}header h1{margin:0;font-size:22px}
header p{margin:4px 0 0;color:#c9d3de;font-size:13px}
nav{padding:10px 28px;background:#e9edf2;font-size:13px}nav a{margin-right:14px;color:#233142}
main{padding:8px 28px 40px;max-width:1200px}section{background:#fff;border:1px solid #dde3ea;border-radius:6px;
padding:6px 18px 14px;margin:16px 0}h2{font-size:18px;border-bottom:1px solid #e4e8ee;padding-bottom:6px}
table{border-collapse:collapse;margin:8px 0 14px;font-size:13px}caption{text-align:left;font-weight:600;
padding:4px 0}th,td{border:1px solid #d6dce4;padding:3px 8px;text-align:right}th{background:#f0f3f7}
td:first-child,th:first-child{text-align:left}figure{margin:10px 0}figure img{max-width:100%;height:auto;
border:1px solid #e4e8ee}figcaption{font-size:13px;color:#4a5663}.scroll{max-height:420px;overflow:auto}
section#attention{border:2px solid #b3261e;background:#fff6f5}section#attention h2{color:#b3261e}
@media print{body{background:#fff}nav{display:none}.scroll{max-height:none;overflow:visible}
section{break-inside:auto;border:none}tr,figure,caption{break-inside:avoid}thead{display:table-header-group}
main{max-width:none}}
"""

_SCRIPT = """
window.addEventListener('load',function(){var imgs=document.images,ok=0;
for(var i=0;i<imgs.length;i++){if(imgs[i].complete&&imgs[i].naturalWidth>0){ok++;}}
document.body.setAttribute('data-figures-decoded',String(ok));document.body.setAttribute('data-ready','1');});
"""


def render_html(title: str, subtitle: str, sections: Sequence[Section]) -> str:
    """The whole report as one HTML string."""
    anchors = [s.anchor for s in sections]
    if len(set(anchors)) != len(anchors):
        raise InputError(f"report sections need unique anchors, got {anchors}")
    nav = " ".join(f'<a href="#{html.escape(s.anchor)}">{html.escape(s.title)}</a>' for s in sections)
    n_fig = sum(isinstance(b, Figure) for s in sections for b in s.blocks)
    body = "\n".join(_section(s) for s in sections)
    return (
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\">"
        f"<title>{html.escape(title)}</title><meta name=\"viewport\" content=\"width=device-width\">"
        f"<style>{_CSS}</style><script>{_SCRIPT}</script></head>\n"
        f'<body data-figures="{n_fig}"><header><h1>{html.escape(title)}</h1><p>{html.escape(subtitle)}</p></header>'
        f"<nav>{nav}</nav><main>\n{body}\n</main></body></html>\n"
    )


def _section(section: Section) -> str:
    parts = [f'<section id="{html.escape(section.anchor)}"><h2>{html.escape(section.title)}</h2>']
    for block in section.blocks:
        if isinstance(block, Table):
            parts.append(_table(block))
        elif isinstance(block, Figure):
            data = base64.b64encode(block.png).decode("ascii")
            parts.append(
                f'<figure><img alt="{html.escape(block.caption)}" src="data:image/png;base64,{data}">'
                f"<figcaption>{html.escape(block.caption)}</figcaption></figure>"
            )
        else:
            parts.append(f"<p>{html.escape(block.body)}</p>")
    parts.append("</section>")
    return "\n".join(parts)


def _table(table: Table) -> str:
    head = "".join(f"<th>{html.escape(str(c))}</th>" for c in table.columns)
    rows = "".join("<tr>" + "".join(f"<td>{_cell(v, table.digits)}</td>" for v in row) + "</tr>" for row in table.rows)
    wrap = ' class="scroll"' if len(table.rows) > 25 else ""
    return (f"<div{wrap}><table><caption>{html.escape(table.caption)}</caption><thead><tr>{head}</tr></thead>"
            f"<tbody>{rows}</tbody></table></div>")


def _cell(value: object, digits: int) -> str:
    if isinstance(value, float):
        if math.isnan(value):
            return "–"
        return html.escape(f"{value:.{digits}g}" if abs(value) < 1e5 else f"{value:.{digits}e}")
    return html.escape(str(value))
