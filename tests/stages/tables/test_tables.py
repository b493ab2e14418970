"""The three table formats from one Table, rounding, and snapshots of the bundled results."""

from __future__ import annotations

import re

import numpy as np
import pandas as pd
import pytest

from solver.pipeline import Runner
from solver.scenario import load_scenario
from solver.stages.tables import DASH, Table, num, to_csv, to_latex, to_markdown
from tests.conftest import DATA


def _table(rows=(("A_1", "1.50", "x|y"), ("B", "-", "5 %"))) -> Table:
    return Table("demo", "Demo", ("Drone", "Length [m]", "Note"), tuple(rows), "lrl")


def test_number_rounding_and_missing_values():
    assert num(1.23456, 2) == "1.23"
    assert num(-0.0001, 2) == "0.00"  # no negative zero
    assert num(float("nan")) == DASH and num(float("inf")) == DASH and num(None) == DASH
    assert num(2.5, 0) in ("2", "3")


def test_csv_has_the_headers_and_cells():
    text = to_csv(_table())
    frame = pd.read_csv(pd.io.common.StringIO(text), dtype=str, keep_default_na=False)
    assert list(frame.columns) == ["Drone", "Length [m]", "Note"]
    assert frame.iloc[0].tolist() == ["A_1", "1.50", "x|y"]


def test_latex_is_booktabs_with_escaped_text():
    text = to_latex(_table())
    assert "\\toprule" in text and "\\midrule" in text and "\\bottomrule" in text
    assert "\\begin{tabular}{lrl}" in text
    assert "A\\_1" in text and "5 \\%" in text
    # one line per row between midrule and bottomrule
    body = text.split("\\midrule")[1].split("\\bottomrule")[0].strip().splitlines()
    assert len(body) == 2


def test_markdown_is_a_pipe_table_with_numbers_right_aligned():
    lines = to_markdown(_table()).strip().splitlines()
    assert lines[0] == "| Drone | Length [m] | Note |"
    assert lines[1] == "|:---|---:|:---|"
    assert lines[2] == "| A_1 | 1.50 | x\\|y |"  # a pipe inside a cell is escaped
    assert len(lines) == 4


def test_long_tables_are_cut_with_a_line_that_says_so():
    rows = tuple((f"D{k}", f"{k}.00", "") for k in range(12))
    md = to_markdown(_table(rows), max_rows=5, more="{n} more in tables/{name}.csv")
    assert md.count("\n| D") == 5 and "7 more in tables/demo.csv" in md
    tex = to_latex(_table(rows), max_rows=5, more="{n} more in tables/{name}.csv")
    assert "\\multicolumn{3}{l}{7 more in tables/demo.csv}" in tex


def test_a_table_refuses_ragged_rows():
    with pytest.raises(ValueError, match="3 cells"):
        Table("bad", "Bad", ("a", "b", "c"), (("1", "2"),), "lll")


# ----------------------------------------------------------------------------------------------
# Snapshots of the result tables of the small bundled datasets.
# Regenerate after an intended change of results with:  pytest tests/stages/tables --force-regen
# ----------------------------------------------------------------------------------------------

NUMBER = re.compile(r"^-?\d+(\.\d+)?(e[-+]?\d+)?$")


def _long(table: Table) -> pd.DataFrame:
    """One row per cell: numbers in ``value`` (compared with a tolerance), the rest in ``text``."""
    rows = []
    for r, cells in enumerate(table.rows):
        for head, cell in zip(table.header, cells):
            plain = cell.replace(",", "")
            is_num = bool(NUMBER.match(plain))
            rows.append(
                {"row": r, "column": head, "text": "" if is_num else cell,
                 "value": float(plain) if is_num else np.nan}
            )
    return pd.DataFrame(rows)


@pytest.fixture(scope="module", params=["sanity", "plane"])
def bundled_tables(request, tmp_path_factory, sanity_shared):
    if request.param == "sanity":  # the shared run: its settings up to the tables are these
        return "sanity", sanity_shared[2].results["tables"]
    sc = load_scenario(DATA / f"{request.param}.yaml")
    out = tmp_path_factory.mktemp(request.param)
    report = Runner(sc, out, overrides=["fidelity.runs=2", "safety.runs=2", "safety.validation_runs=2", "fidelity.workers=1"], log=None).run(until="tables")
    return request.param, report.results["tables"]


def test_result_tables_match_their_snapshots(bundled_tables, dataframe_regression):
    name, tables = bundled_tables
    frames = []
    for t in tables.tables:
        if t.volatile and t.name != "strategies":
            continue
        long = _long(t)
        if t.name == "strategies":  # everything but the solve times
            long = long[~long["column"].str.startswith("Solve time")]
        long.insert(0, "table", t.name)
        frames.append(long)
    snapshot = pd.concat(frames, ignore_index=True)
    dataframe_regression.check(
        snapshot, basename=f"tables_{name}", default_tolerance={"atol": 0.011, "rtol": 0.0}
    )
