"""``solver compare``: two runs of an ablation side by side, checked against each run's own
tables and figures; bad input refused before anything is written."""

from __future__ import annotations

import re

import pandas as pd
import pytest

from solver.cli import main
from tests.conftest import copied_run


@pytest.fixture(scope="module")
def ablation(sanity_shared, tmp_path_factory):
    """The shared sanity run and a copy planned with prioritized planning instead of the MILP
    (its figures as PNG only, what the page shows)."""
    base = sanity_shared[1]
    other, _ = copied_run(sanity_shared, tmp_path_factory.mktemp("ablation") / "prioritized",
                          ["schedule.strategy=prioritized", "figures.formats=png"], until="figures")
    return base, other


def _cell(folder, label: str) -> str:
    frame = pd.read_csv(folder / "tables" / "results.csv", dtype=str, keep_default_na=False)
    return frame.loc[frame.iloc[:, 0] == label].iloc[0, 1]


def test_the_page_and_table_set_the_runs_side_by_side(ablation, tmp_path, capsys):
    base, other = ablation
    out = tmp_path / "cmp"
    assert main(["compare", str(base), str(other), "--out", str(out), "--names", "milp,prioritized"]) == 0
    assert "compare.html" in capsys.readouterr().out
    md = (out / "compare.md").read_text(encoding="utf-8")
    head = md.split("## Headline numbers", 1)[1].split("##", 1)[0]
    assert "| quantity | unit | milp | prioritized |" in head
    for label in ("Makespan (trajectories)", "Least separation", "Violation probability"):
        row = next(line for line in head.splitlines() if line.startswith(f"| {label} |"))
        assert row.split("|")[3:5] == [f" {_cell(base, label)} ", f" {_cell(other, label)} "], row
    settings = md.split("## Settings that differ", 1)[1].split("## Figures", 1)[0]
    assert "| schedule.strategy | milp | prioritized |" in settings
    assert "fidelity.runs" not in settings  # the same in both
    page = (out / "compare.html").read_text(encoding="utf-8")
    images = re.findall(r'<img src="([^"]+)"', page)
    assert len(images) >= 2 * 10 and all((out / src).resolve().is_file() for src in images)
    assert all(not src.startswith(("/", "http")) for src in re.findall(r'(?:src|href)="([^"]+)"', page))
    assert re.search(r"<img src=\"[^\"]*prioritized/figures/top_view\.png\"", page)


def test_bad_input_names_the_folder_and_writes_nothing(ablation, tmp_path, capsys):
    base, _ = ablation
    out = tmp_path / "cmp"
    assert main(["compare", str(base), "--out", str(out)]) == 2
    assert "at least two run folders" in capsys.readouterr().err
    assert main(["compare", str(base), str(tmp_path), "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"compare {tmp_path}: no result tables" in err and err.count("\n") == 1
    assert main(["compare", str(base), str(tmp_path / "nowhere"), "--out", str(out)]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert main(["compare", str(base), str(base), "--out", str(out)]) == 2
    assert "the labels must differ" in capsys.readouterr().err
    assert not out.exists()
