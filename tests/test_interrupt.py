"""Interrupted runs: Ctrl-C (SIGINT to the whole process group, as a terminal sends it) and
SIGTERM (to the main process, as ``kill`` sends it) while a stage runs.

Each case starts ``python -m solver run --until fidelity`` on a copy of an output folder that
holds the stages before the one to interrupt, so the run skips to that stage at once; the signal is sent as
the stage before it reports. Then: exit status 130 or 143, one line, no traceback; no temporary
folder or half-written file; every stage folder left intact (its files match its manifest); no
worker process left running; and the next run resumes after the last finished stage.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from solver import files as art
from solver.pipeline.registry import STAGE_NAMES
from tests.conftest import DATA, REPO

SETTINGS = [  # without the margin loop, which flies before the stages interrupted here
    "--set", "fidelity.runs=4", "--set", "fidelity.workers=2", "--set", "animations.max_frames=20",
    "--set", "safety.margin=0",
]
DONE = re.compile(r"^(\w+)\s+(?:\d+\.\d+ s|up to date)\s")


@pytest.fixture(scope="module")
def finished(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("finished") / "sanity"
    subprocess.run(
        [sys.executable, "-m", "solver", "run", str(DATA / "sanity.yaml"), "--out", str(out), "--quiet", *SETTINGS,
         "--until", "trajectory"],
        cwd=REPO, check=True, timeout=600,
    )
    return out


def _intact(folder: Path) -> bool:
    manifest = json.loads((folder / "manifest.json").read_text())
    return all(art.sha256_file(folder / name) == digest for name, digest in manifest["outputs"].items())


def _survivors(marker: str) -> list[int]:
    """Processes still running whose command line names ``marker`` (our out folder)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                cmd = (entry / "cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
            except OSError:
                continue
            if marker in cmd:
                found.append(int(entry.name))
    return found


def _as_at_a_terminal() -> None:
    """SIGINT as a terminal's program has it: a job started in the background of a script (a
    CI runner, say) inherits SIGINT ignored, and Python then leaves it ignored."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.skipif(not Path("/proc").is_dir(), reason="needs /proc to look for stray workers")
@pytest.mark.parametrize(
    "first,sig,group",
    [
        ("trajectory", signal.SIGTERM, False),  # lands in trajectory or fidelity
        ("fidelity", signal.SIGINT, True),  # a pool of two workers: the terminal's Ctrl-C reaches them too
        ("fidelity", signal.SIGTERM, False),  # only the main process is told: it must stop its workers
    ],
)
def test_interrupted_run_keeps_finished_stages_and_resumes(finished, tmp_path, first, sig, group):
    out = tmp_path / "out"
    shutil.copytree(finished, out)
    for name in STAGE_NAMES[STAGE_NAMES.index(first):]:
        shutil.rmtree(out / name, ignore_errors=True)
    kept = {name: (out / name / "manifest.json").read_bytes() for name in STAGE_NAMES[: STAGE_NAMES.index(first)]}
    trigger = STAGE_NAMES[STAGE_NAMES.index(first) - 1]
    cmd = [sys.executable, "-m", "solver", "run", str(DATA / "sanity.yaml"), "--out", str(out), *SETTINGS]
    proc = subprocess.Popen(
        cmd + ["--until", "fidelity"], cwd=REPO, stderr=subprocess.PIPE, text=True, start_new_session=True,
        preexec_fn=_as_at_a_terminal,
    )
    lines = []
    try:
        for line in proc.stderr:
            lines.append(line)
            m = DONE.match(line)
            if m and m.group(1) == trigger:
                time.sleep(0.3)  # into the stage's work
                if group:
                    os.killpg(proc.pid, sig)
                else:
                    proc.send_signal(sig)
                break
        _, rest = proc.communicate(timeout=120)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    lines += rest.splitlines(keepends=True)
    err = "".join(lines)
    assert proc.returncode == (130 if sig == signal.SIGINT else 143), err
    assert "Traceback" not in err
    assert err.strip().splitlines()[-1].startswith("interrupted" if sig == signal.SIGINT else "terminated")

    deadline = time.time() + 10
    while _survivors(str(out)) and time.time() < deadline:
        time.sleep(0.2)
    assert not _survivors(str(out)), "worker processes outlived the run"
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")], "temporary folders left behind"
    finished_now = [m.group(1) for m in map(DONE.match, lines) if m]
    for name in STAGE_NAMES:
        if (out / name).exists():
            assert _intact(out / name), name
    for name, manifest in kept.items():
        assert (out / name / "manifest.json").read_bytes() == manifest
    interrupted = next(n for n in STAGE_NAMES if n not in finished_now)
    assert not (out / interrupted).exists()

    again = subprocess.run(cmd + ["--until", interrupted], cwd=REPO, capture_output=True, text=True, timeout=600)
    assert again.returncode == 0, again.stderr
    status = {m.group(1): m.group(0) for m in map(DONE.match, again.stderr.splitlines()) if m}
    for name in STAGE_NAMES[: STAGE_NAMES.index(interrupted)]:
        assert "up to date" in status[name], again.stderr
    assert "up to date" not in status[interrupted]
    assert _intact(out / interrupted)


class _Swallows:
    """Sends SIGTERM to this process from ``__del__``, where Python prints the exception its
    handler raises as "Exception ignored" and drops it (as in ``os.fork``'s hooks)."""

    def __del__(self) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(1000):  # the handler runs between these bytecodes
            pass


def test_a_swallowed_sigterm_still_drops_the_stage_and_stops_the_run(tmp_path, monkeypatch, capsys):
    from solver import cli
    from solver.pipeline.runner import Runner

    swallowed = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: swallowed.append(u.exc_type))
    compute = Runner._compute

    def compute_then_swallow(self, stage, inputs, progress):
        result = compute(self, stage, inputs, progress)
        if stage.name == "paths":
            _Swallows()  # dropped at once: __del__ runs here
        return result

    monkeypatch.setattr(Runner, "_compute", compute_then_swallow)
    out = tmp_path / "out"
    status = cli.main(["run", str(DATA / "sanity.yaml"), "--out", str(out), "--until", "conflicts", *SETTINGS])
    assert swallowed and issubclass(swallowed[0], KeyboardInterrupt), "the signal's exception got through"
    assert status == 143
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("terminated")
    assert (out / "scenario").is_dir() and _intact(out / "scenario")
    assert not (out / "paths").exists() and not (out / "conflicts").exists()
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL


def test_a_sigterm_swallowed_after_the_last_stage_still_ends_the_run_as_terminated(tmp_path, monkeypatch, capsys):
    from solver import cli
    from solver.pipeline.runner import Runner

    swallowed = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: swallowed.append(u.exc_type))
    say = Runner._say

    def say_then_swallow(self, line):
        say(self, line)
        if line.startswith("paths "):  # the last stage asked for has been committed
            _Swallows()

    monkeypatch.setattr(Runner, "_say", say_then_swallow)
    out = tmp_path / "out"
    status = cli.main(["run", str(DATA / "sanity.yaml"), "--out", str(out), "--until", "paths", *SETTINGS])
    assert swallowed and status == 143
    assert capsys.readouterr().err.strip().splitlines()[-1].startswith("terminated")
    assert _intact(out / "paths")  # the stage finished before the signal stays


def test_a_swallowed_signal_leaves_no_traceback_on_the_terminal_and_stays_pending(capsys, monkeypatch):
    # Python's default report of an exception it swallows (here in __del__, in CI in os.fork's
    # logging hook) would print "Exception ignored ... Traceback"; the handlers leave it out
    from solver import interrupt

    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)  # Python's, not pytest's
    with pytest.raises(interrupt.Terminated), interrupt.handling():
        _Swallows()
        assert "Traceback" not in capsys.readouterr().err
        interrupt.check()
    assert sys.unraisablehook is sys.__unraisablehook__


class _FailsAfter:
    """Raises in ``__del__``, where Python prints what it swallows (as logging's fork hook did
    once a swallowed SIGTERM had left its lock untaken: "cannot release un-acquired lock")."""

    def __del__(self) -> None:
        raise RuntimeError("cannot release un-acquired lock")


def test_what_python_swallows_while_a_signal_is_pending_leaves_no_traceback(capsys, monkeypatch):
    # while an interruption is pending, Python's reports of the exceptions it swallows are left
    # out (the run is stopping); with none pending they are printed as ever
    from solver import interrupt

    monkeypatch.setattr(sys, "unraisablehook", sys.__unraisablehook__)  # Python's, not pytest's
    with interrupt.handling():
        _FailsAfter()
        assert "RuntimeError" in capsys.readouterr().err  # nothing pending: reported
    with pytest.raises(interrupt.Terminated), interrupt.handling():
        _Swallows()
        _FailsAfter()
        assert "Traceback" not in capsys.readouterr().err
        interrupt.check()


@pytest.mark.parametrize("had", [False, True])
def test_a_signal_while_a_stage_folder_is_committed_leaves_no_temporary_and_the_old_folder(tmp_path, monkeypatch, had):
    # a SIGTERM landing in the commit's fsyncs (seen in a make test: '.trajectory.tmp-<pid>'
    # left in the run folder): the interruption goes on up, the temporary is gone, and a folder
    # the stage had from before is there as it was
    from solver import files

    final = tmp_path / "trajectory"
    if had:
        final.mkdir()
        (final / "old.txt").write_text("old")

    def interrupted(path):
        raise KeyboardInterrupt

    monkeypatch.setattr(files, "_fsync", interrupted)
    with pytest.raises(KeyboardInterrupt), files.AtomicDir(final) as tmp:
        (tmp / "new.txt").write_text("new")
    assert sorted(p.name for p in tmp_path.iterdir()) == (["trajectory"] if had else [])
    if had:
        assert [p.name for p in final.iterdir()] == ["old.txt"]
