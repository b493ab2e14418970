"""The forked pools: their results in order, and here, one after another, in a daemonic process
(which may have no children)."""

from __future__ import annotations

import multiprocessing as mp

import pytest

from solver.pool import forked_map

pytestmark = pytest.mark.skipif("fork" not in mp.get_all_start_methods(), reason="forked pools need fork")


def _square(x: int) -> int:
    return x * x


def _report(queue, work) -> None:
    try:
        queue.put(work())
    except BaseException as exc:  # the parent shows it
        queue.put(repr(exc))


def _in_a_daemon(work, timeout: float = 120.0):
    """What ``work()`` returns (or the repr of what it raised) in a daemonic forked process."""
    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    child = ctx.Process(target=_report, args=(queue, work), daemon=True)
    child.start()
    got = queue.get(timeout=timeout)
    child.join(timeout=60)
    return got


def test_a_forked_map_gives_its_results_in_order_even_in_a_daemonic_process():
    assert list(forked_map(_square, range(6), 2, "test.workers")) == [0, 1, 4, 9, 16, 25]
    assert _in_a_daemon(lambda: list(forked_map(_square, range(6), 2, "test.workers"))) == [0, 1, 4, 9, 16, 25]


def _plan() -> int:
    from solver.scenario import load_scenario
    from solver.stages.conflicts import ConflictsConfig, find_conflicts
    from solver.stages.paths import PathsConfig, plan_paths
    from tests.conftest import DATA

    scenario = load_scenario(DATA / "swap.yaml")
    paths = plan_paths(scenario, PathsConfig(workers=2))
    return len(find_conflicts(scenario, paths, ConflictsConfig(workers=2)))


def test_the_stages_pools_plan_in_a_daemonic_process():
    # asked for two workers each, the paths and the conflicts plan here, one drone or pair after
    # another, where a process may have no children
    got = _in_a_daemon(_plan)
    assert isinstance(got, int) and got > 0, got
