"""An export of a run that stopped before the closed loop says that its plan keeps no buffers."""

from __future__ import annotations

from solver.cli import main
from tests.conftest import DATA


def test_an_export_of_an_unsized_plan_says_so(tmp_path, capsys):
    run = tmp_path / "run"
    assert main(["run", str(DATA / "sanity.yaml"), "--out", str(run), "--until", "trajectory", "--quiet"]) == 0
    assert main(["export", str(run), "--format", "setpoints"]) == 0
    err = capsys.readouterr().err
    assert "keeps no safety buffers" in err and "--until fidelity" in err
