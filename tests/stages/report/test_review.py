"""The review page's parts (:mod:`solver.stages.report.review`). The page of a whole run -- what it
holds, links only inside the run's folder, drawn by headless Chromium -- is tested with the
report's run in ``test_report.py``."""

from __future__ import annotations

from solver.stages.report.review import PDF_LINK, headline, table_html, without_pdf
from solver.stages.tables import Table, TableSet


def test_a_table_becomes_html_with_its_cells_escaped():
    t = Table("x", "A <title>", ("Quantity", "Value", "Unit"), (("a & b", "1.50", "m"),), "lrl", keys=("ab",))
    out = table_html(t)
    assert out.startswith('<table id="table-x">') and "a &amp; b" in out and "A &lt;title&gt;" in out
    assert '<td style="text-align:right">1.50</td>' in out
    cards = headline(TableSet((Table("results", "R", ("Q", "V", "U"), (("Least clearance", "8.01", "m"),), "lrl",
                                     keys=("min_clearance",)),), "en"))
    assert cards == [{"label": "Least clearance", "value": "8.01", "unit": "m", "table": "results"}]
    assert "report.pdf (not built" in without_pdf(f"<p>{PDF_LINK}x</p>", "en")
