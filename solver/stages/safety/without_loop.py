"""The buffers decided without flying the closed loop: given ones, none for fixed-speed drones
or an uncoordinated plan, and the stand-in of a run that stops before ``fidelity``; and the
smoothing allowance every mode keeps."""

from __future__ import annotations

from typing import Any

from ...motion.smooth import allowance
from ...scenario import Scenario
from .config import SafetyConfig
from .result import SafetyResult


def smoothing_allowance(scenario: Scenario, configs: dict[str, Any] | None) -> float:
    """:attr:`SafetyResult.smoothing` for the run's settings (0 without them, or unless the
    trajectories are ``smooth``)."""
    traj, sched = (configs or {}).get("trajectory"), (configs or {}).get("schedule")
    if traj is None or sched is None or traj.method != "smooth":
        return 0.0
    return allowance(scenario.drones, sched.accel_reserve, traj.jerk_reserve, traj.window_share)


def provisional_margins(
    scenario: Scenario, cfg: SafetyConfig, configs: dict[str, Any] | None = None
) -> SafetyResult | None:
    """The buffers of a run that stops before the closed loop (``fidelity``): ``auto`` is not
    sized (mode ``unsized``: the problem's own distances, and the smoothing's allowance); None
    for the other settings, which :func:`plan_margins` decides without flying anything."""
    e = smoothing_allowance(scenario, configs)
    if decided_without_loop(scenario, cfg, configs, e) is not None:
        return None
    return SafetyResult(
        "unsized", 0.0, 0.0, cfg.target_violation,
        note="the buffers are sized with the closed loop, which a run that stops before fidelity does "
        "not fly: planned with the problem's own distances",
        smoothing=e,
    )


def decided_without_loop(
    scenario: Scenario, cfg: SafetyConfig, configs: dict[str, Any] | None, e: float
) -> SafetyResult | None:
    """The buffers decided without the loop (given ones, fixed-speed drones, nobody
    coordinated), with the smoothing allowance ``e`` [m], or None where the loop sizes them."""
    fixed = cfg.buffers()
    if fixed is not None:
        mode = "off" if fixed == (0.0, 0.0) else "fixed"
        return SafetyResult(mode, fixed[0], fixed[1], cfg.target_violation, smoothing=e)
    if any(d.fixed_speed for d in scenario.drones):
        return SafetyResult(
            "fixed-speed", 0.0, 0.0, cfg.target_violation,
            note="fixed-speed drones fly their own model: no buffers", smoothing=e,
        )
    schedule = (configs or {}).get("schedule")
    if schedule is not None and schedule.strategy == "none":
        return SafetyResult(
            "off", 0.0, 0.0, cfg.target_violation,
            note="schedule.strategy=none coordinates nobody: no buffers are sized for it", smoothing=e,
        )
    return None
