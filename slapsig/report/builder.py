"""A builder of self-contained HTML report pages from Jinja2 templates.

Commands that write results (``slapsig analyse``, ``slapsig validate``, ...)
add headings, text, notes, a verdict, tables and figures to a :class:`Report`
and save it as one HTML file, as ``mne.Report`` does: the parts are plain
data, rendered by the templates in ``slapsig/report/templates``
(``page.html.jinja``, one macro per kind of part in ``parts.jinja``, the
style sheet ``style.css``) with autoescaping on.  Figures are embedded as
base64 PNG (or linked by a path relative to the page); there is no script
and nothing is fetched, so the page opens anywhere, also when mailed on its
own, and it fits a 1280 px window (images scale down, long words wrap).

    rep = Report("slapsig analyse: run12.tdms")
    rep.add_note("SYNTHETIC data")
    rep.add_heading("Events")
    rep.add_table(events_per_side, caption="events per side")
    rep.add_table(all_events, caption="all events", collapsed=True)
    rep.add_figure("scalogram_ts.png", caption="TS scalogram")
    with rep.details("Processing history"):
        rep.add_text(step)
    rep.save("analysis/report.html")
"""

from __future__ import annotations

import base64
import contextlib
import functools
import math
import numbers
import os
import re
from collections.abc import Iterator, Mapping, Sequence
from pathlib import Path
from typing import Any

from slapsig.errors import FileFormatError

__all__ = ["Report", "VERDICT_STATUSES"]

#: Kinds of verdict (the colour of its box).
VERDICT_STATUSES = ("agrees", "partly", "disagrees")


@functools.cache
def _environment() -> Any:
    import jinja2

    return jinja2.Environment(
        loader=jinja2.PackageLoader("slapsig.report", "templates"),
        autoescape=True,
        undefined=jinja2.StrictUndefined,
        keep_trailing_newline=True,
        trim_blocks=False,
        lstrip_blocks=False,
    )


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


def _slug(text: str, taken: set[str]) -> str:
    base = re.sub(r"[^a-z0-9]+", "-", text.lower()).strip("-") or "section"
    slug, n = base, 2
    while slug in taken:
        slug, n = f"{base}-{n}", n + 1
    taken.add(slug)
    return slug


class Report:
    """An HTML page built from parts, in the order they are added.

    Parameters
    ----------
    title : str
        Page title and top heading.
    toc : bool
        List the level-2 headings as links below the title.
    """

    def __init__(self, title: str, *, toc: bool = False) -> None:
        self.title = str(title)
        self.toc = bool(toc)
        self._parts: list[dict[str, Any]] = []
        self._target: list[dict[str, Any]] = self._parts
        self._ids: set[str] = set()
        self._headings: list[dict[str, str]] = []

    def _add(self, part: dict[str, Any]) -> Report:
        self._target.append(part)
        return self

    # ------------------------------------------------------------ content
    def add_heading(self, text: str, level: int = 2) -> Report:
        """A section heading (``level`` 2 to 4; 1 is the title), with an anchor."""
        level = min(max(int(level), 2), 4)
        hid = _slug(str(text), self._ids)
        if level == 2 and self._target is self._parts:
            self._headings.append({"id": hid, "text": str(text)})
        return self._add({"kind": "heading", "level": level, "text": str(text), "id": hid})

    def add_text(self, text: str, *, small: bool = False) -> Report:
        """A paragraph of plain text (escaped; blank lines start new paragraphs)."""
        paras = [p.strip() for p in str(text).split("\n\n") if p.strip()]
        if not paras:
            return self
        return self._add({"kind": "text", "paragraphs": paras, "small": bool(small)})

    def add_note(self, text: str) -> Report:
        """A highlighted note (e.g. that the data are SYNTHETIC)."""
        return self._add({"kind": "note", "text": str(text)})

    def add_code(self, text: str) -> Report:
        """Preformatted text (settings, a command line)."""
        return self._add({"kind": "code", "text": str(text)})

    def add_verdict(
        self,
        status: str,
        headline: str,
        numbers: Sequence[tuple[str, str]] = (),
        lines: Sequence[str] = (),
    ) -> Report:
        """A verdict box: ``status`` (one of :data:`VERDICT_STATUSES`) sets
        its colour; ``headline`` in plain words, a few ``(label, value)``
        numbers, and explaining ``lines``."""
        if status not in VERDICT_STATUSES:
            raise ValueError(f"verdict status {status!r}: expected one of {', '.join(VERDICT_STATUSES)}")
        return self._add(
            {
                "kind": "verdict",
                "status": status,
                "headline": str(headline),
                "numbers": [{"label": str(k), "value": str(v)} for k, v in numbers],
                "lines": [str(s) for s in lines],
            }
        )

    def add_table(
        self,
        data: Any,
        *,
        caption: str | None = None,
        float_format: str = "{:.4g}",
        max_rows: int | None = 200,
        index: bool = False,
        collapsed: bool = False,
        links: Mapping[str, Sequence[str | None]] | None = None,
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
        collapsed : bool
            Fold the table away under its caption (HTML ``<details>``): long
            tables stay out of the way until opened.
        links : mapping of str to sequence, optional
            Column name -> one address per row (None: no link), relative to
            the page: the cells of that column link there.
        """
        columns, rows = self._table_rows(data, index=index)
        shown = rows if max_rows is None else rows[:max_rows]
        cells = [
            [{"value": t, "text": is_text} for t, is_text in (_fmt(v, float_format) for v in row)] for row in shown
        ]
        for col, hrefs in (links or {}).items():
            j = columns.index(col)
            for row, href in zip(cells, hrefs, strict=False):
                row[j]["href"] = href
        return self._add(
            {
                "kind": "table",
                "caption": None if caption is None else str(caption),
                "columns": [str(c) for c in columns],
                "rows": cells,
                "more": len(rows) - len(shown),
                "n_rows": len(rows),
                "collapsed": bool(collapsed),
            }
        )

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
        if embed:
            mime = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}.get(
                p.suffix.lower(), "application/octet-stream"
            )
            src = f"data:{mime};base64," + base64.b64encode(p.read_bytes()).decode("ascii")
        else:
            base = Path(relative_to) if relative_to is not None else p.parent
            src = Path(os.path.relpath(p, base)).as_posix()
        return self._add({"kind": "figure", "src": src, "alt": caption or p.name, "file": p.name, "caption": caption})

    @contextlib.contextmanager
    def details(self, summary: str, *, open: bool = False) -> Iterator[Report]:
        """Parts added inside the block go into one collapsible ``<details>``
        section titled ``summary`` (open at first with ``open``)."""
        part: dict[str, Any] = {"kind": "details", "summary": str(summary), "open": bool(open), "parts": []}
        outer = self._target
        outer.append(part)
        self._target = part["parts"]
        try:
            yield self
        finally:
            self._target = outer

    # ------------------------------------------------------------- output
    def to_html(self) -> str:
        """The page as a string."""
        page = _environment().get_template("page.html.jinja")
        return page.render(title=self.title, parts=self._parts, toc=self._headings if self.toc else [])

    def save(self, path: str | os.PathLike[str]) -> Path:
        """Write the page (UTF-8) and return its path."""
        p = Path(path)
        p.write_text(self.to_html(), encoding="utf-8")
        return p
