"""The import layers, checked on the source (``make lint`` runs this module): every import of a
``solver`` module, at the top of a file or inside a function, goes down the layers

    command line > sweep > pipeline > stages > verifier > scenario > foundations

or stays in its layer, and a stage imports only the stages before it (or itself)."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

from solver.pipeline.registry import STAGE_NAMES

SOLVER = Path(__file__).resolve().parents[1] / "solver"
LAYERS = {
    "command line": ("solver.cli", "solver.__main__", "solver.compare", "solver.export"),
    "sweep": ("solver.sweep",),
    "pipeline": ("solver.pipeline",),
    "stages": ("solver.stages",),
    "verifier": ("solver.verify",),
    "scenario": ("solver.scenario", "solver.variants", "solver.generate", "solver.study_block"),
}
ORDER = ["foundations", "scenario", "verifier", "stages", "pipeline", "sweep", "command line"]
STAGE_OF = {  # the stage a module of solver/stages belongs to (its package, or as named here)
    "solver.stages.drawing": "scenario",  # the drawing the animation and the figures share: no stage's
}


def module_name(path: Path) -> str:
    parts = path.relative_to(SOLVER.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def layer(module: str) -> str:
    for name, prefixes in LAYERS.items():
        if any(module == p or module.startswith(p + ".") for p in prefixes):
            return name
    return "foundations"


def stage(module: str) -> str | None:
    for prefix in sorted(STAGE_OF, key=len, reverse=True):
        if module == prefix or module.startswith(prefix + "."):
            return STAGE_OF[prefix]
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "stages" else None


def imports(path: Path) -> list[tuple[int, str]]:
    """Every ``solver`` module a file imports, with the line."""
    me = module_name(path)
    package = me.split(".") if path.name == "__init__.py" else me.split(".")[:-1]
    found = []
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.ImportFrom):
            base = package[: len(package) - node.level + 1] if node.level else []
            target = ".".join([*base, node.module] if node.module else base)
            names = [f"{target}.{a.name}" for a in node.names]
            found += [(node.lineno, n if (SOLVER.parent / n.replace(".", "/")).with_suffix(".py").exists()
                       or (SOLVER.parent / n.replace(".", "/")).is_dir() else target) for n in names]
        elif isinstance(node, ast.Import):
            found += [(node.lineno, a.name) for a in node.names]
    return [(line, m) for line, m in found if m == "solver" or m.startswith("solver.")]


def violations() -> list[str]:
    out = []
    for path in sorted(SOLVER.rglob("*.py")):
        me = module_name(path)
        for line, target in imports(path):
            if target == "solver" or target == me:
                continue
            file = SOLVER.parent / target.replace(".", "/")
            if not (file.with_suffix(".py").is_file() or (file / "__init__.py").is_file()):
                out.append(f"{path.relative_to(SOLVER.parent)}:{line} imports {target}, which does not exist")
                continue
            a, b = ORDER.index(layer(me)), ORDER.index(layer(target))
            where = f"{path.relative_to(SOLVER.parent)}:{line} imports {target}"
            if b > a:
                out.append(f"{where}: {layer(me)} may not import {layer(target)}")
            sa, sb = stage(me), stage(target)
            if sa and sb and sa in STAGE_NAMES and sb in STAGE_NAMES and STAGE_NAMES.index(sb) > STAGE_NAMES.index(sa):
                out.append(f"{where}: stage {sa} may not import the later stage {sb}")
    return out


def test_every_import_goes_down_the_layers():
    assert violations() == []


def test_the_check_sees_an_upward_import(tmp_path, monkeypatch):
    assert layer("solver.scenario") == "scenario" and layer("solver.stages.study") == "stages"
    assert layer("solver.tangent") == "foundations" and layer("solver.cli") == "command line"
    probe = tmp_path / "solver"
    probe.mkdir()
    (probe / "scenario.py").write_text("def _f():\n    from .stages.study import run_study\n")
    (probe / "stages").mkdir()
    (probe / "stages" / "paths.py").write_text("from .trajectory import plan_trajectories\n")
    (probe / "stages" / "trajectory.py").write_text("def f():\n    from .dubins import Segment\n")
    (probe / "stages" / "study.py").write_text("")
    monkeypatch.setattr(sys.modules[__name__], "SOLVER", probe)
    found = violations()
    assert any("scenario.py" in v and "scenario may not import stages" in v for v in found)
    assert any("stage paths may not import the later stage trajectory" in v for v in found)
    assert any("imports solver.stages.dubins, which does not exist" in v for v in found)


def test_the_pipeline_knows_the_stages_only_through_their_record_and_the_registry():
    """The runner, the manifests and the cache import no stage but the ``Stage`` record, directly
    or through another module; the registry names the stage modules and loads them, importing
    none by name."""
    for name in ("runner.py", "manifest.py", "cache.py", "registry.py"):
        path = SOLVER / "pipeline" / name
        stages = {m for _, m in imports(path) if m.startswith("solver.stages")}
        assert stages <= {"solver.stages.base", "solver.stages.base.PSEUDO_INPUTS"}, (name, stages)
    code = (
        "import sys, solver.pipeline.runner, solver.pipeline.registry; "
        "print(sorted(m for m in sys.modules if m.startswith('solver.stages')))"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=SOLVER.parent)
    assert proc.returncode == 0, proc.stderr
    assert ast.literal_eval(proc.stdout.strip()) == ["solver.stages", "solver.stages.base"]
