"""Command line: ``solver run | validate | generate | sweep | compare | export | templates export``.

Exit status: 0 success; 1 internal error (a bug: rerun with ``--debug`` for the traceback);
2 bad input (scenario, settings, arguments, stored artifacts), nothing written; 3 a valid problem
without a solution (the reason is printed); 4 the run could not finish for a reason outside the
problem (a solver gave up, a worker died, a file could not be written); 130 interrupted (Ctrl-C,
SIGINT); 143 terminated (SIGTERM). Interrupted or terminated, the stages already finished are
kept, the one running leaves nothing behind, and the next run resumes after the last finished.
"""

from __future__ import annotations

import argparse
import os
import shlex
import sys
import tempfile
from pathlib import Path

import yaml

from . import __version__, interrupt
from .errors import ConfigError, RunFailure, ScenarioError, SolverError
from .interrupt import Terminated
from .pipeline.registry import STAGE_NAMES
from .scenario import MAX_GRID_CELLS, grid_shape, load_scenario, parse_scenario
from .scenario.generate import DEFAULT_OBSTACLES, KINDS, generate


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> None:  # one line, status 2
        self.exit(2, f"{self.prog}: error: {message}\n")


def _parser() -> argparse.ArgumentParser:
    p = _Parser(prog="solver", description="Multi-drone cooperative trajectory planning.")
    p.add_argument("--version", action="version", version=f"solver {__version__}")
    p.add_argument("--debug", action="store_true", help="show tracebacks")
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)

    _run_parser(sub)

    val = sub.add_parser("validate", help="check a scenario file and print a summary")
    val.add_argument("scenario", type=Path)

    gen = sub.add_parser("generate", help="write a random scenario")
    gen.add_argument("--kind", required=True, choices=KINDS)
    gen.add_argument("--drones", required=True, type=int)
    gen.add_argument(
        "--obstacles",
        type=int,
        help="number of obstacles (default: "
        + ", ".join(f"{k} {v}" for k, v in DEFAULT_OBSTACLES.items())
        + ")",
    )
    gen.add_argument("--seed", required=True, type=int)
    gen.add_argument("-o", "--output", required=True, type=Path)

    _sweep_parser(sub)

    cmp_ = sub.add_parser("compare", help="set several runs side by side (one page and a Markdown table)")
    cmp_.add_argument("runs", nargs="+", type=Path, metavar="RUN", help="run folders written by `solver run`")
    cmp_.add_argument("--out", type=Path, help="folder of compare.html and compare.md (outputs/compare/)")
    cmp_.add_argument("--names", help="labels of the runs, comma-separated (default: the folder names)")

    _export_parser(sub)

    tpl = sub.add_parser("templates", help="the report templates")
    tpl_sub = tpl.add_subparsers(dest="action", required=True, parser_class=_Parser)
    exp = tpl_sub.add_parser("export", help="copy the bundled report templates into a new folder")
    exp.add_argument("folder", type=Path)
    return p


def _run_parser(sub) -> None:
    """``solver run``."""
    run = sub.add_parser("run", help="run the pipeline on a scenario")
    run.add_argument("scenario", type=Path)
    run.add_argument("--out", type=Path, help="output folder (default outputs/<scenario name>/)")
    group = run.add_mutually_exclusive_group()
    group.add_argument("--until", choices=STAGE_NAMES, help="last stage to run")
    group.add_argument("--only", choices=STAGE_NAMES, help="rerun one stage from stored upstream artifacts")
    run.add_argument("--force", action="store_true", help="rerun stages even when up to date")
    run.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="SECTION.KEY=VALUE",
        help="override a stage setting, e.g. paths.climb_weight=2 (repeatable)",
    )
    run.add_argument(
        "--lang",
        choices=("en", "zh"),
        help="language of the report, tables, figures and animations (the same as --set "
        "report.lang=...; default: the scenario's report.lang, else en)",
    )
    run.add_argument(
        "--templates",
        type=Path,
        metavar="DIR",
        help="report templates to use instead of the bundled ones (start from `solver templates export DIR`)",
    )
    run.add_argument("--quiet", action="store_true", help="no progress lines")


def _sweep_parser(sub) -> None:
    """``solver sweep``."""
    sw = sub.add_parser("sweep", help="run the pipeline over a grid of parameter values")
    sw.add_argument("scenario", type=Path)
    sw.add_argument(
        "--param",
        dest="params",
        action="append",
        required=True,
        metavar="PATH=VALUES",
        help="a scenario path (safety.separation, drones.B.v_max, a parameters: name) or a stage "
        "setting (schedule.objective) = a comma list or start:stop:step (repeatable: a grid)",
    )
    sw.add_argument("--zip", action="store_true", help="pair the --param values instead of a grid")
    sw.add_argument("--until", default="schedule", choices=STAGE_NAMES, help="last stage of each variant")
    sw.add_argument("--runs", type=int, help="Monte Carlo runs per variant (fidelity.runs)")
    sw.add_argument("--executor", default="local", choices=("local", "dask"))
    sw.add_argument("--workers", type=int, help="processes (default: the cores; dask LocalCluster: 2)")
    sw.add_argument("--scheduler", metavar="ADDRESS", help="a Dask scheduler, tcp://host:8786")
    sw.add_argument("--out", type=Path, help="sweep folder (default outputs/<scenario name>/sweep/)")
    sw.add_argument("--set", dest="overrides", action="append", default=[], metavar="SECTION.KEY=VALUE")
    sw.add_argument("--lang", choices=("en", "zh"), help="language of the plots")
    sw.add_argument("--quiet", action="store_true", help="no progress lines")


def _export_parser(sub) -> None:
    """``solver export``."""
    ex = sub.add_parser("export", help="write a run's verified plan in a flight stack's files")
    ex.add_argument("run", type=Path, metavar="RUN", help="a run folder with a finished trajectory stage")
    ex.add_argument("--format", required=True, choices=("crazyswarm", "setpoints", "qgc"))
    ex.add_argument("--out", type=Path, help="folder to write (default RUN/export/<format>/, replaced whole)")
    ex.add_argument(
        "--origin", metavar="LAT,LON,ALT",
        help="qgc: where the scenario's (0, 0, 0) is, degrees and metres (ALT: the ground's altitude)",
    )
    ex.add_argument(
        "--yaw", choices=("zero", "heading"),
        help="crazyswarm, setpoints: yaw 0 (default) or along the flight",
    )
    ex.add_argument(
        "--max-pieces", type=int, help="crazyswarm: pieces per upload (default 31, a Crazyflie's memory)"
    )
    ex.add_argument(
        "--refit", type=float, metavar="M",
        help="crazyswarm: refit flights longer than --max-pieces into fewer pieces within M metres, "
        "verified again",
    )
    ex.add_argument("--rate", type=float, help="setpoints: rows per second (default 50)")
    ex.add_argument("--frame", choices=("ned", "enu"), help="setpoints: ned (PX4, default) or enu")
    ex.add_argument(
        "--tolerance", type=float, help="qgc: metres the thinned mission may leave the timed key points (0.1)"
    )


MAX_MESSAGE = 400
"""Longest error line printed (a value quoted from a hostile file can be long)."""


def _one_line(text: str) -> str:
    line = " ".join(str(text).split())
    return line if len(line) <= MAX_MESSAGE else line[: MAX_MESSAGE - 3] + "..."


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    with interrupt.handling():
        return _main(args)


def _command(args: argparse.Namespace) -> int:
    if args.command == "run":
        return _run(args)
    if args.command == "validate":
        return _validate(args)
    if args.command == "templates":
        return _templates(args)
    if args.command == "sweep":
        return _sweep(args)
    if args.command == "compare":
        return _compare(args)
    if args.command == "export":
        return _export(args)
    return _generate(args)


def _main(args: argparse.Namespace) -> int:
    try:
        status = _command(args)
        interrupt.check()  # a signal whose exception was swallowed after the last stage's check
        return status
    except SolverError as exc:
        if args.debug:
            raise
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        return exc.exit_status
    except KeyboardInterrupt as exc:
        what = "terminated" if isinstance(exc, Terminated) else "interrupted"
        print(f"{what}: finished stages are kept, the next run resumes after them", file=sys.stderr)
        return 143 if isinstance(exc, Terminated) else 130
    except OSError as exc:  # the disk, not the problem: full, read-only, gone
        if args.debug:
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {_one_line(where + (exc.strerror or str(exc)))}", file=sys.stderr)
        return RunFailure.exit_status
    except Exception as exc:  # a bug: one line unless --debug
        if args.debug:
            raise
        print(
            f"internal error: {_one_line(f'{type(exc).__name__}: {exc}')} (rerun with --debug for details)",
            file=sys.stderr,
        )
        return 1


def _check_out(out: Path, flag: str) -> None:
    """Refuse an output folder that cannot be one, before anything is written."""
    if out.exists() and not out.is_dir():
        raise ConfigError(f"{flag} {out}: is a file, not a folder")
    parent = out
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise ConfigError(f"{flag} {out}: {parent} is a file, not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{flag} {out}: {parent} is not writable")


def _run(args: argparse.Namespace) -> int:
    from .pipeline import Runner  # the stages load here, not for `validate` or `generate`
    from .pipeline.registry import lang_sections

    scenario = load_scenario(args.scenario)
    out = args.out if args.out is not None else Path("outputs") / scenario.name
    _check_out(out, "--out" if args.out is not None else "the output folder")
    overrides = list(args.overrides)
    command = ["python", "-m", "solver", "run", str(args.scenario)]
    if args.out is not None:
        command += ["--out", str(args.out)]
    if args.lang:
        overrides += [f"{section}.lang={args.lang}" for section in lang_sections()]
        command += ["--lang", args.lang]
    if args.templates is not None:
        if not args.templates.is_dir():
            raise ConfigError(f"--templates {args.templates}: no such folder")
        overrides.append(f"report.templates={args.templates.resolve()}")
        command += ["--templates", str(args.templates)]
    for item in args.overrides:
        command += ["--set", item]
    runner = Runner(
        scenario,
        out,
        overrides=overrides,
        scenario_file=args.scenario,
        log=None if args.quiet else sys.stderr,
        command=shlex.join(command),
    )
    runner.run(until=args.until, only=args.only, force=args.force)
    if not args.quiet:
        print(f"outputs in {out}/", file=sys.stderr)
    return 0


_PLURAL = {"box": "boxes", "cylinder": "cylinders", "sphere": "spheres"}


def _validate(args: argparse.Namespace) -> int:
    s = load_scenario(args.scenario)
    dim = s.dimension
    shape = grid_shape(s.bounds_min, s.bounds_max, s.resolution, dim)
    cells = shape[0] * shape[1] * shape[2]

    def pt(p) -> str:
        return "(" + ", ".join(f"{v:g}" for v in p[:dim]) + ")"

    kinds: dict[str, int] = {}
    for o in s.obstacles:
        kinds[o.kind] = kinds.get(o.kind, 0) + 1
    lines = [
        f"{args.scenario}: valid scenario {s.name!r} ({dim}D)",
        f"  world      {pt(s.bounds_min)} .. {pt(s.bounds_max)} m, resolution {s.resolution:g} m",
        f"  grid       {' x '.join(map(str, shape[:dim]))} = {cells:,} cells (limit {MAX_GRID_CELLS:,})",
        f"  safety     clearance {s.obstacle_clearance:g} m, separation {s.separation:g} m",
        "  obstacles  "
        + (", ".join(f"{n} {_PLURAL[k] if n > 1 else k}" for k, n in kinds.items()) or "none"),
        f"  drones     {len(s.drones)}",
    ]
    shown = s.drones[:15]
    for d in shown:
        dist = float(((d.goal - d.start) ** 2).sum() ** 0.5)
        limits = (
            f"fixed speed {d.v_max:g} m/s, turning radius >= {d.min_turn_radius:g} m"
            if d.fixed_speed
            else f"v_max {d.v_max:g} m/s, a_max {d.a_max:g} m/s^2"
        )
        lines.append(
            f"    {d.id:<10} {pt(d.start)} -> {pt(d.goal)}  {dist:.0f} m, {limits}, "
            f"departs >= {d.earliest_departure:g} s"
        )
    if len(s.drones) > len(shown):
        lines.append(f"    ... and {len(s.drones) - len(shown)} more")
    for c in s.couplings:
        pair = f"{s.drones[c.drones[0]].id} and {s.drones[c.drones[1]].id}"
        lines.append(f"  coupling   {c.type}: {pair}, obstacle {c.obstacle}")
    if s.settings:
        lines.append(f"  settings   {', '.join(s.settings)}")
    if s.study is not None:
        parts = [o.label for o in s.study.objectives] + [w.label for w in s.study.sweeps]
        lines.append(f"  study      {', '.join(parts)}")
    if s.report_lang or s.report_title:
        title = f", title {s.report_title!r}" if s.report_title else ""
        lines.append(f"  report     lang {s.report_lang or 'en'}{title}")
    if s.sensitivity:
        for path, values in s.sensitivity:
            lines.append(f"  sensitivity {path}: {', '.join(str(v) for v in values)}")
    print("\n".join(lines))
    return 0


def _sweep(args: argparse.Namespace) -> int:
    from . import sweep as sw
    from .stages.report.sweep_files import write_sweep

    scenario = load_scenario(args.scenario)
    params = [sw.parse_param(item) for item in args.params]
    out = args.out if args.out is not None else Path("outputs") / scenario.name / "sweep"
    _check_out(out, "--out" if args.out is not None else "the sweep folder")
    if args.workers is not None and args.workers < 1:
        raise ConfigError(f"--workers must be at least 1, got {args.workers}")
    specs = sw.plan_sweep(
        scenario, params, out, until=args.until, overrides=args.overrides, runs=args.runs,
        zipped=args.zip, scenario_file=args.scenario,
    )
    log = None if args.quiet else sys.stderr
    if log:
        head = f"sweep: {len(specs)} variants of {scenario.name} up to {args.until}"
        print(f"{head} ({args.executor})", file=log)
    rows = sw.execute(specs, args.executor, args.workers, args.scheduler, sw.Progress(len(specs), log))
    frame = sw.results_frame(params, rows)
    lang = args.lang or scenario.report_lang or "en"
    write_sweep(frame, [p.path for p in params], out, args.until, lang, scenario.digest())
    ok = int((frame["status"] == "ok").sum())
    if log:
        print(f"sweep: {ok}/{len(frame)} variants solved; results in {out}/results.csv", file=log)
        if args.out is None:
            print(
                f"sweep: the report shows it after `python -m solver run {args.scenario}` (only the "
                "report stage re-runs when the rest is up to date)",
                file=log,
            )
    return 0 if ok else 3


def _compare(args: argparse.Namespace) -> int:
    from .compare import read_run, write_comparison

    if len(args.runs) < 2:
        raise ConfigError(f"compare needs at least two run folders, got {len(args.runs)}")
    names = [p.resolve().name for p in args.runs]
    if args.names:
        names = [n.strip() for n in args.names.split(",")]
    if len(names) != len(args.runs) or not all(names):
        raise ConfigError(f"--names {args.names!r}: one non-empty label per run ({len(args.runs)})")
    if len(set(names)) != len(names):
        raise ConfigError(f"--names {','.join(names)}: the labels must differ (name the runs with --names)")
    for p in args.runs:
        if not p.is_dir():
            raise ConfigError(f"compare {p}: no such folder")
    runs = [read_run(p, n) for p, n in zip(args.runs, names)]  # all read before anything is written
    out = args.out if args.out is not None else Path("outputs") / "compare"
    _check_out(out, "--out")
    md, page = write_comparison(runs, out)
    print(f"wrote {page} and {md}")
    return 0


_EXPORT_OPTIONS = {  # option -> the formats it belongs to
    "origin": ("qgc",), "yaw": ("crazyswarm", "setpoints"), "max_pieces": ("crazyswarm",),
    "rate": ("setpoints",), "frame": ("setpoints",), "tolerance": ("qgc",), "refit": ("crazyswarm",),
}


def _export(args: argparse.Namespace) -> int:
    from .export import ExportOptions, export_run

    given = {}
    for name, formats in _EXPORT_OPTIONS.items():
        value = getattr(args, name)
        if value is None:
            continue
        if args.format not in formats:
            flag = "--" + name.replace("_", "-")
            raise ConfigError(f"{flag} belongs to --format {' or '.join(formats)}, not {args.format}")
        given[name] = value
    if "origin" in given:
        parts = given["origin"].split(",")
        try:
            given["origin"] = tuple(float(x) for x in parts)
        except ValueError:
            given["origin"] = ()
        if len(given["origin"]) != 3:
            raise ConfigError(
                f"--origin {args.origin!r}: give LAT,LON,ALT (three numbers, degrees and metres)"
            )
    if args.out is not None:
        _check_out(args.out, "--out")
    done = export_run(args.run, args.format, args.out, ExportOptions(**given))
    print(f"wrote {done.folder}/ ({len(done.files)} files and index.csv). {done.line}", file=sys.stderr)
    return 0


def _templates(args: argparse.Namespace) -> int:
    from .stages.report import export_templates

    written = export_templates(args.folder)
    print(
        f"wrote {len(written)} templates to {args.folder}/; use them with "
        f"`solver run SCENARIO.yaml --templates {args.folder}`",
        file=sys.stderr,
    )
    return 0


def _generate(args: argparse.Namespace) -> int:
    if args.seed < 0:
        raise ConfigError(f"--seed must be zero or positive, got {args.seed}")
    data = generate(args.kind, args.drones, args.obstacles, args.seed)
    parse_scenario(data)  # never write a file the loader would refuse
    text = yaml.safe_dump(data, sort_keys=False, default_flow_style=None, width=100)
    out: Path = args.output
    if out.is_dir():
        raise ScenarioError(f"-o {out}: is a directory")
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.name}.", dir=out.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as fh:
            fh.write(text)
        os.replace(tmp, out)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    print(f"wrote {out}: {len(data['drones'])} drones, {len(data['obstacles'])} obstacles", file=sys.stderr)
    return 0
