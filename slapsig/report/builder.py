"""A small builder of self-contained HTML report pages.

Commands that write results (``slapsig analyse``, ``validate``, ...) add
headings, text, notes, tables and figures to a :class:`Report` and save it
as one HTML file: figures are embedded as base64 PNG (or linked by a path
relative to the page), tables come from pandas DataFrames or mappings, and
everything is escaped.  No template engine, no JavaScript, one small style
sheet: the page opens anywhere, also when mailed on its own.

    rep = Report("slapsig analyse: run12.tdms")
    rep.add_note("SYNTHETIC data")
    rep.add_heading("Events")
    rep.add_table(events_per_side, caption="events per side")
    rep.add_figure("scalogram_ts.png", caption="TS scalogram")
    rep.save("analysis/report.html")
"""

from __future__ import annotations

import base64
import html
import math
import numbers
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from slapsig.errors import FileFormatError

__all__ = ["Report"]

_STYLE = """
body { font-family: system-ui, -apple-system, "Segoe UI", sans-serif; margin: 2em auto; max-width: 1200px;
       padding: 0 1em; color: #222; line-height: 1.4; }
h1 { font-size: 1.6em; border-bottom: 2px solid #444; padding-bottom: .2em; }
h2 { font-size: 1.25em; margin-top: 1.6em; border-bottom: 1px solid #bbb; }
h3 { font-size: 1.05em; margin-top: 1.2em; }
table { border-collapse: collapse; margin: .6em 0 1em; font-size: .88em; }
caption { caption-side: top; text-align: left; font-weight: 600; padding: .2em 0; }
th, td { border: 1px solid #ccc; padding: .2em .55em; text-align: right; }
th { background: #f0f0f0; }
td.text, th.text { text-align: left; }
.note { border-left: 5px solid #c0392b; background: #fdecea; padding: .6em 1em; margin: 1em 0; font-weight: 600; }
figure { margin: 1em 0 1.6em; }
figure img { max-width: 100%; border: 1px solid #ddd; }
figcaption { font-size: .9em; color: #444; }
pre { background: #f6f6f6; padding: .6em; overflow-x: auto; font-size: .85em; }
.small { font-size: .85em; color: #555; }
"""


def _fmt(v: Any, float_format: str) -> tuple[str, bool]:
    """Text of a table cell and whether it is text (left-aligned) rather than a number."""
    if v is None:
        return "", True
    if isinstance(v, bool):
        return str(v), True
    if isinstance(v, numbers.Integral):
        return str(int(v)), False
    if isinstance(v, numbers.Real):
        f = float(v)
        if math.isnan(f):
            return "", False
        return float_format.format(f + 0.0), False  # + 0.0: no "-0"
    try:  # pandas NA and friends
        import pandas as pd

        if pd.isna(v):
            return "", True
    except (TypeError, ValueError):
        pass
    if isinstance(v, (list, tuple)):
        return ", ".join(_fmt(x, float_format)[0] for x in v), True
    return str(v), True


class Report:
    """An HTML page built from parts, in the order they are added.

    Parameters
    ----------
    title : str
        Page title and top heading.
    """

    def __init__(self, title: str) -> None:
        self.title = str(title)
        self._parts: list[str] = []

    # ------------------------------------------------------------ content
    def add_heading(self, text: str, level: int = 2) -> Report:
        """A section heading (``level`` 2 or 3; 1 is the title)."""
        level = min(max(int(level), 2), 4)
        self._parts.append(f"<h{level}>{html.escape(str(text))}</h{level}>")
        return self

    def add_text(self, text: str, *, small: bool = False) -> Report:
        """A paragraph of plain text (escaped; blank lines start new paragraphs)."""
        cls = ' class="small"' if small else ""
        for para in str(text).split("\n\n"):
            if para.strip():
                self._parts.append(f"<p{cls}>{html.escape(para.strip())}</p>")
        return self

    def add_note(self, text: str) -> Report:
        """A highlighted note (e.g. that the data are SYNTHETIC)."""
        self._parts.append(f'<div class="note">{html.escape(str(text))}</div>')
        return self

    def add_code(self, text: str) -> Report:
        """Preformatted text (settings, a command line)."""
        self._parts.append(f"<pre>{html.escape(str(text))}</pre>")
        return self

    def add_table(
        self,
        data: Any,
        *,
        caption: str | None = None,
        float_format: str = "{:.4g}",
        max_rows: int | None = 200,
        index: bool = False,
    ) -> Report:
        """A table from a DataFrame, a mapping (two columns: key, value) or a
        sequence of mappings (one row each).

        Parameters
        ----------
        data : DataFrame, Mapping or sequence of Mapping
        caption : str, optional
        float_format : str
            Format of real numbers (``str.format`` syntax).
        max_rows : int, optional
            Rows shown; the rest are counted in a last row.
        index : bool
            Show a DataFrame's index as the first column.
        """
        columns, rows = self._table_rows(data, index=index)
        shown = rows if max_rows is None else rows[:max_rows]
        out = ["<table>"]
        if caption:
            out.append(f"<caption>{html.escape(str(caption))}</caption>")
        out.append("<thead><tr>" + "".join(f"<th>{html.escape(str(c))}</th>" for c in columns) + "</tr></thead>")
        out.append("<tbody>")
        for row in shown:
            cells = []
            for v in row:
                text, is_text = _fmt(v, float_format)
                cls = ' class="text"' if is_text else ""
                cells.append(f"<td{cls}>{html.escape(text)}</td>")
            out.append("<tr>" + "".join(cells) + "</tr>")
        if len(shown) < len(rows):
            out.append(
                f'<tr><td class="text" colspan="{len(columns)}">... {len(rows) - len(shown)} more rows '
                "(see the CSV)</td></tr>"
            )
        out.append("</tbody></table>")
        self._parts.append("".join(out))
        return self

    @staticmethod
    def _table_rows(data: Any, *, index: bool) -> tuple[list[str], list[list[Any]]]:
        import pandas as pd

        if isinstance(data, pd.DataFrame):
            df = data.reset_index() if index else data
            return [str(c) for c in df.columns], df.to_numpy(dtype=object).tolist()
        if isinstance(data, Mapping):
            return ["", ""], [[k, v] for k, v in data.items()]
        if isinstance(data, Sequence) and not isinstance(data, (str, bytes)):
            rows = list(data)
            cols: list[str] = []
            for r in rows:
                for k in r:
                    if k not in cols:
                        cols.append(k)
            return cols, [[r.get(k) for k in cols] for r in rows]
        raise TypeError(f"add_table takes a DataFrame, a mapping or a sequence of mappings, not {type(data).__name__}")

    def add_figure(
        self,
        path: str | os.PathLike[str],
        *,
        caption: str | None = None,
        embed: bool = True,
        relative_to: str | os.PathLike[str] | None = None,
    ) -> Report:
        """A figure from an image file.

        Parameters
        ----------
        path : path
            The image (PNG, JPEG, SVG); it must exist.
        caption : str, optional
        embed : bool
            Embed the image as base64 (a self-contained page); else link it
            by its path relative to ``relative_to`` (the page's folder).
        """
        p = Path(path)
        if not p.is_file():
            raise FileFormatError(f"figure {p} does not exist; write it before adding it to the report")
        alt = html.escape(caption or p.name)
        if embed:
            mime = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}.get(
                p.suffix.lower(), "application/octet-stream"
            )
            src = f"data:{mime};base64," + base64.b64encode(p.read_bytes()).decode("ascii")
        else:
            base = Path(relative_to) if relative_to is not None else p.parent
            src = html.escape(Path(os.path.relpath(p, base)).as_posix())
        cap = f"<figcaption>{html.escape(caption)}</figcaption>" if caption else ""
        self._parts.append(f'<figure><img src="{src}" alt="{alt}" data-file="{html.escape(p.name)}">{cap}</figure>')
        return self

    # ------------------------------------------------------------- output
    def to_html(self) -> str:
        """The page as a string."""
        t = html.escape(self.title)
        body = "\n".join(self._parts)
        return (
            f'<!DOCTYPE html>\n<html lang="en">\n<head>\n<meta charset="utf-8">\n<title>{t}</title>\n'
            f"<style>{_STYLE}</style>\n</head>\n<body>\n<h1>{t}</h1>\n{body}\n</body>\n</html>\n"
        )

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the page (UTF-8) and return its path."""
        p = Path(path)
        p.write_text(self.to_html(), encoding="utf-8")
        return p
