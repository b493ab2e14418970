"""The import layers, checked on the source (``make lint`` runs this module): every import of a
``solver`` module, at the top of a file or inside a function, goes down the layers

    command line > sweep > pipeline > stages > verifier > scenario > foundations

or stays in its layer, a stage imports only the stages before it (or itself), no module imports
itself through others (no cycle, function-local imports included), and the top of ``solver/``
holds the command line, the layers' packages and foundations that more than one part uses."""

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
    "scenario": ("solver.scenario", "solver.scenario.variants", "solver.scenario.generate", "solver.scenario.study_design"),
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
            if not _is_module(target.split(".")):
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
    assert layer("solver.geometry.tangent") == "foundations" and layer("solver.cli") == "command line"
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


def import_graph() -> dict[str, set[str]]:
    """Every module of the package and the modules it imports (a package's ``__init__`` under
    the package's name), function-local imports included."""
    graph = {}
    for path in sorted(SOLVER.rglob("*.py")):
        me, found = module_name(path), set()
        for _, target in imports(path):
            parts = target.split(".")
            while parts and not _is_module(parts):
                parts.pop()
            if parts and ".".join(parts) != me:
                found.add(".".join(parts))
        graph[me] = found
    return graph


def _is_module(parts: list[str]) -> bool:
    file = SOLVER.parent.joinpath(*parts)
    return file.with_suffix(".py").is_file() or (file / "__init__.py").is_file()


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components of more than one module (Tarjan's algorithm, without
    recursion)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    found = []
    for root in graph:
        if root in index:
            continue
        work = [(root, iter(sorted(graph.get(root, ()))))]
        index[root] = low[root] = len(index)
        stack.append(root), on_stack.add(root)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w), on_stack.add(w)
                    work.append((w, iter(sorted(graph.get(w, ())))))
                elif w in on_stack:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                component = []
                while True:
                    w = stack.pop()
                    on_stack.discard(w)
                    component.append(w)
                    if w == v:
                        break
                if len(component) > 1:
                    found.append(sorted(component))
    return found


def test_no_module_imports_itself_through_others():
    assert cycles(import_graph()) == []


def test_the_cycle_check_sees_a_cycle_through_a_function_local_import():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}, "e": set()}
    assert cycles(graph) == [["a", "b", "c"]]
    assert cycles({"a": {"b"}, "b": set()}) == []


def owner(module: str) -> str:
    """What a module belongs to: its stage, its layer, or (a foundation) its top-level name."""
    name = stage(module)
    if name is not None:
        return f"stage {name}"
    if layer(module) != "foundations":
        return layer(module)
    return ".".join(module.split(".")[:2])


def lone_foundations(graph: dict[str, set[str]]) -> list[str]:
    """The foundations at the top of ``solver/`` that one stage, one layer or one other
    foundation alone imports: they belong inside it."""
    users: dict[str, set[str]] = {}
    for me, targets in graph.items():
        for target in targets:
            top = ".".join(target.split(".")[:2])
            if owner(me) != top:
                users.setdefault(top, set()).add(owner(me))
    tops = {".".join(m.split(".")[:2]) for m in graph} - {"solver", "solver.__main__"}
    return sorted(
        f"{t} is used by {', '.join(sorted(users.get(t, ()))) or 'nothing'} alone"
        for t in tops if layer(t) == "foundations" and len(users.get(t, ())) < 2
    )


def test_the_top_of_solver_holds_what_more_than_one_part_uses():
    assert lone_foundations(import_graph()) == []


def test_the_check_sees_a_foundation_one_stage_alone_uses():
    graph = {
        "solver.bend": set(),
        "solver.files": set(),
        "solver.stages.trajectory.drones": {"solver.bend", "solver.files"},
        "solver.stages.paths.search": {"solver.files"},
    }
    assert lone_foundations(graph) == ["solver.bend is used by stage trajectory alone"]


MODULE_LINES = 600
FUNCTION_LINES = 80


def oversized(root: Path) -> list[str]:
    """The modules of ``MODULE_LINES`` lines or more and the functions (methods included, their
    docstrings counted) of ``FUNCTION_LINES`` or more under ``root``."""
    out = []
    for path in sorted(root.rglob("*.py")):
        text = path.read_text(encoding="utf-8")
        where = path.relative_to(root.parent)
        if text.count("\n") >= MODULE_LINES:
            out.append(f"{where}: {text.count(chr(10))} lines")
        for node in ast.walk(ast.parse(text)):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines >= FUNCTION_LINES:
                    out.append(f"{where}:{node.lineno} {node.name}: {lines} lines")
    return out


def test_every_module_is_under_600_lines_and_every_function_under_80():
    assert oversized(SOLVER) == []


def test_the_size_check_sees_a_long_function_and_a_long_module(tmp_path):
    (tmp_path / "solver").mkdir()
    body = "\n".join(f"    x{i} = {i}" for i in range(FUNCTION_LINES))
    (tmp_path / "solver" / "long.py").write_text(f"def f():\n{body}\n" + "\n" * MODULE_LINES)
    found = oversized(tmp_path / "solver")
    assert any("long.py:1 f" in v for v in found)
    assert any(v.endswith(f": {MODULE_LINES + FUNCTION_LINES + 1} lines") for v in found)
