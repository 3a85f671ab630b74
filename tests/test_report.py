"""The HTML page builder (slapsig.report)."""

from __future__ import annotations

import base64
import html
import re

import numpy as np
import pandas as pd
import pytest

from slapsig.errors import FileFormatError
from slapsig.report import Report


def _png(path, value=0.3):
    from matplotlib.figure import Figure

    fig = Figure(figsize=(2, 1))
    fig.subplots().plot([0, 1], [0, value])
    fig.savefig(path, dpi=50)
    return path


def test_page_holds_tables_text_and_escapes(tmp_path):
    df = pd.DataFrame({"side": ["TS", "ATS"], "n": [12, 7], "mean_deg": [9.8642, 175.25], "x": [np.nan, -0.0]})
    rep = Report("analysis <run 12>")
    rep.add_note("SYNTHETIC data")
    rep.add_heading("Events & levels")
    rep.add_text("first paragraph\n\nsecond <b>not bold</b>")
    rep.add_table(df, caption="clusters", float_format="{:.3f}")
    rep.add_table({"file": "a.tdms", "sha256": "ab" * 32})
    rep.add_table([{"a": 1, "b": 2.5}, {"a": 3, "c": "z"}])
    page = rep.save(tmp_path / "r.html").read_text(encoding="utf-8")
    assert page.startswith("<!DOCTYPE html>") and page.rstrip().endswith("</html>")
    assert "<title>analysis &lt;run 12&gt;</title>" in page
    assert "Events &amp; levels" in page and "&lt;b&gt;not bold&lt;/b&gt;" in page
    assert page.count("<p>") == 2 and 'class="note"' in page
    cells = re.findall(r"<td[^>]*>(.*?)</td>", page)
    # the numbers of the tables, formatted; NaN empty, no "-0"
    for v in ("TS", "ATS", "12", "7", "9.864", "175.250", "a.tdms", "ab" * 32, "2.5", "z", "0.000"):
        assert v in cells, v
    assert "-0.000" not in cells and ">nan<" not in page.lower()
    # a sequence of mappings takes the union of their keys as columns
    assert re.search(r"<th>a</th><th>b</th><th>c</th>", page)


def test_long_tables_are_cut_and_say_so():
    rep = Report("t")
    rep.add_table(pd.DataFrame({"i": np.arange(100)}), max_rows=10)
    page = rep.to_html()
    assert "<td>9</td>" in page and "<td>10</td>" not in page
    assert "90 more rows" in page


def test_figures_embedded_or_linked(tmp_path):
    a = _png(tmp_path / "a.png")
    (tmp_path / "sub").mkdir()
    b = _png(tmp_path / "sub" / "b.png", 0.8)
    rep = Report("figs")
    rep.add_figure(a, caption="first & only")
    rep.add_figure(b, embed=False, relative_to=tmp_path)
    page = rep.to_html()
    m = re.search(r'src="data:image/png;base64,([A-Za-z0-9+/=]+)"', page)
    assert m and base64.b64decode(m.group(1)) == a.read_bytes()
    assert 'src="sub/b.png"' in page
    assert html.escape("first & only") in page
    with pytest.raises(FileFormatError, match="does not exist"):
        rep.add_figure(tmp_path / "missing.png")
    with pytest.raises(TypeError, match="DataFrame"):
        rep.add_table(42)


def test_verdict_details_collapsed_tables_and_contents():
    rep = Report("v <1>", toc=True)
    rep.add_heading("Verdict")
    rep.add_verdict("disagrees", "Model <late>", [("explained", "12 %"), ("lag", "+15 deg")], ["line & one"])
    rep.add_heading("Match")
    rep.add_table(pd.DataFrame({"a": np.arange(5)}), caption="pairs", collapsed=True)
    with rep.details("history", open=True):
        rep.add_text("step <1>")
        rep.add_heading("inside", level=3)
    rep.add_heading("Match")  # a second heading of the same text gets its own anchor
    page = rep.to_html()
    assert '<section class="verdict disagrees">' in page and "Model &lt;late&gt;" in page
    assert "<li>explained: <b>12 %</b></li>" in page and "line &amp; one" in page
    assert "<details><summary>pairs (5 rows)</summary>" in page and "<caption>" not in page
    assert re.search(r"<details open><summary>history</summary>\s*<p>step &lt;1&gt;</p>", page)
    # contents: the level-2 headings outside sections, linked to their anchors
    assert re.findall(r'<a href="#([^"]+)">', page) == ["verdict", "match", "match-2"]
    assert 'id="inside"' in page and page.count('id="match') == 2
    with pytest.raises(ValueError, match="verdict status"):
        rep.add_verdict("maybe", "x")


def test_templates_ship_with_the_package():
    # the page is rendered from the package's templates, so they must travel with it (hatchling puts every
    # file of the package into the wheel); and the page asks for nothing outside itself
    from importlib.resources import files

    tpl = files("slapsig.report") / "templates"
    assert {p.name for p in tpl.iterdir()} >= {"page.html.jinja", "parts.jinja", "style.css"}
    page = Report("t").to_html()
    assert "<style>" in page and "http" not in page and "<script" not in page
