"""``report.html``: one page with a run's viewer, pictures and plots, and each stage's figures.

The plots (:mod:`.report_plots`, PNG embedded as data URIs) say what the
stage table said; the numbers stay below them, folded, for the reader who
wants them. The viewer (``hdt view``, a page beside the report) is embedded
in an ``<iframe>``.
"""

from __future__ import annotations

import base64
import html
import json
from pathlib import Path
from typing import Any

from .. import __version__

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }
h1 { font-size: 1.5em; } h2 { font-size: 1.15em; margin-top: 1.6em; }
table { border-collapse: collapse; margin: .5em 0; font-size: .9em; }
td, th { border: 1px solid #ccc; padding: .25em .6em; text-align: left; vertical-align: top; }
th { background: #f3f3f3; } code { font-size: .9em; }
figure { display: inline-block; margin: .5em 1em .5em 0; vertical-align: top; }
figure img { max-width: 520px; border: 1px solid #ddd; }
figcaption { font-size: .85em; color: #555; max-width: 520px; }
"""


def _value(v: Any) -> str:
    if isinstance(v, float):
        return f"{v:.4g}"
    if isinstance(v, dict | list):
        text = json.dumps(v, default=str, sort_keys=True)
        return html.escape(text if len(text) < 300 else text[:297] + "...")
    return html.escape(str(v))


def _relative(v: Any, base: Path) -> Any:
    """A path string inside ``base`` as a path relative to it (the report moves with it)."""
    if isinstance(v, str) and v.startswith(str(base) + "/"):
        return v[len(str(base)) + 1 :]
    return v


def _figures(summary: dict, base: Path) -> list[tuple[str, Any]]:
    """The scalar figures of a stage summary worth a row (no long lists); paths inside
    ``base`` relative to it."""
    rows = []
    for k, v in summary.items():
        v = _relative(v, base)
        if isinstance(v, int | float | bool) or (isinstance(v, str) and len(v) < 80):
            rows.append((k, v))
        elif isinstance(v, dict) and all(isinstance(x, int | float) for x in v.values()):
            rows.extend((f"{k}.{kk}", vv) for kk, vv in v.items())
    return rows


def write_report(
    path: Path,
    title: str,
    run: dict,
    pictures: list[tuple[str, str]],
    notes: list[str],
    plots: list[tuple[bytes, str]] = (),
    viewer: str | None = None,
    tables: list[tuple[str, list[str], list[list[Any]]]] = (),
) -> Path:
    """Write the report page.

    Parameters
    ----------
    path : the .html file (pictures are linked relative to its folder)
    run : the result of :func:`hdt_pipeline.pipeline.runner.run_plan`
    pictures : (file name relative to the page, caption)
    notes : lines shown under the title (e.g. skipped materials, conditions read)
    plots : (PNG bytes, caption), embedded; with plots the tables are folded below them
    viewer : the viewer page relative to the report's folder, embedded in an iframe
    tables : (title, header, rows) shown after the stage tables (folded with them)
    """
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(title)}</title><style>{_STYLE}</style></head><body>",
        f"<h1>{html.escape(title)}</h1>",
        f"<p>hdt_pipeline {__version__}; total {run.get('seconds', 0.0):.1f} s</p>",
    ]
    parts += [f"<p>{html.escape(n)}</p>" for n in notes]
    if viewer:
        parts.append(
            f"<h2>Viewer</h2><iframe src='{html.escape(viewer)}' width='1060' height='1000' "
            "style='border:1px solid #ddd'></iframe>"
            f"<p><a href='{html.escape(viewer)}'>open the viewer on its own</a></p>"
        )
    for png, caption in plots:
        data = base64.b64encode(png).decode("ascii")
        parts.append(
            f"<figure><img src='data:image/png;base64,{data}' alt='{html.escape(caption)}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    for rel, caption in pictures:
        parts.append(
            f"<figure><img src='{html.escape(rel)}' alt='{html.escape(caption)}'>"
            f"<figcaption>{html.escape(caption)}</figcaption></figure>"
        )
    if plots:
        parts.append("<details><summary>the numbers</summary>")
    parts.append("<h2>Stages</h2><table><tr><th>stage</th><th>status</th><th>seconds</th></tr>")
    for key, st in run.get("stages", {}).items():
        parts.append(
            f"<tr><td>{html.escape(key)}</td><td>{st['status']}</td>"
            f"<td>{st['seconds']:.2f}</td></tr>"
        )
    parts.append("</table>")
    for key, st in run.get("stages", {}).items():
        rows = _figures(st.get("summary", {}), path.parent.resolve())
        if not rows:
            continue
        parts.append(f"<h2>{html.escape(key)}</h2><table>")
        parts += [f"<tr><th>{html.escape(k)}</th><td>{_value(v)}</td></tr>" for k, v in rows]
        parts.append("</table>")
    for title, header, rows in tables:
        head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
        parts.append(f"<h2>{html.escape(title)}</h2><table><tr>{head}</tr>")
        parts += ["<tr>" + "".join(f"<td>{_value(v)}</td>" for v in row) + "</tr>" for row in rows]
        parts.append("</table>")
    if plots:
        parts.append("</details>")
    parts.append("</body></html>\n")
    path.write_text("\n".join(parts))
    return path
