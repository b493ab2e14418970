"""The HiGHS and CBC solvers of the schedule's MILP through PuLP: a HiGHS that takes a first
solution and stops on Ctrl-C, the solver a config asks for, and how a solve ended."""

from __future__ import annotations

import math
import time
import warnings

import numpy as np
import pulp

from .config import ScheduleConfig

_BANNER_DONE = False


class HiGHS(pulp.HiGHS):
    """PuLP's HiGHS interface with a (partial) first solution, and a solve that Ctrl-C stops.

    ``start`` maps variable names to values; HiGHS completes and uses it as its first
    incumbent. The solve runs in highspy's solver thread while the main thread waits in steps
    of 0.1 s, so that SIGINT and SIGTERM reach Python at once (a plain ``run()`` holds them
    until HiGHS returns, up to ``schedule.time_limit``); on either the solve is cancelled,
    joined, and the interruption goes on up.
    ``deadline`` ``(until, least)``: the solve ends by ``time.perf_counter()`` ``until``, with at
    least ``least`` seconds (None: ``timeLimit`` as given).
    """

    def __init__(
        self, start: dict[str, float], deadline: tuple[float, float] | None = None, **options
    ) -> None:
        super().__init__(**options)
        self.start = start
        self.deadline = deadline

    def buildSolverModel(self, lp):  # noqa: N802 (PuLP's name)
        """PuLP's model handed to HiGHS as PuLP's own method hands it (the same columns, rows,
        coefficients and order), but in one call for the columns and one for the rows instead
        of one per column and per row: on the 200-drone forest's MILP (342,098 rows) a third
        of the Python time of the handing over."""
        import highspy

        h = lp.solverModel
        variables = lp.variables()
        objective = lp.objective
        sign = -1 if lp.sense == pulp.LpMaximize else 1
        n = len(variables)
        cost = np.empty(n)
        lower, upper = np.empty(n), np.empty(n)
        integer = []
        for i, var in enumerate(variables):
            var.index = i
            cost[i] = sign * objective.get(var, 0.0)
            lower[i] = -highspy.kHighsInf if var.lowBound is None else var.lowBound
            upper[i] = highspy.kHighsInf if var.upBound is None else var.upBound
            if var.cat == pulp.LpInteger and self.mip:
                integer.append(i)
        h.addCols(n, cost, lower, upper, 0, np.zeros(n, dtype=np.int32), np.zeros(0, dtype=np.int32),
                  np.zeros(0))
        if integer:
            h.changeColsIntegrality(len(integer), np.array(integer, dtype=np.int32),
                                    np.full(len(integer), int(highspy.HighsVarType.kInteger), dtype=np.uint8))
        rows = lp.constraints()  # in insertion order (PuLP 4.0 API)
        starts, index, value = np.empty(len(rows), dtype=np.int32), [], []
        lo, hi = np.empty(len(rows)), np.empty(len(rows))
        for i, constraint in enumerate(rows):
            starts[i] = len(index)
            for var, coefficient in constraint.items():
                if coefficient != 0:
                    index.append(var.index)
                    value.append(coefficient)
            constraint.index = i
            b, t = constraint.getLb(), constraint.getUb()
            lo[i] = -highspy.kHighsInf if b is None else b
            hi[i] = highspy.kHighsInf if t is None else t
        if len(rows):
            h.addRows(len(rows), lo, hi, len(index), starts, np.array(index, dtype=np.int32),
                      np.array(value, dtype=float))

    def findSolutionValues(self, lp):  # noqa: N802 (PuLP's name)
        """PuLP's, and the node limit (which PuLP 3.3 does not know) like the time limit: the
        incumbent's values, if there is one."""
        import highspy

        h = lp.solverModel
        if h.getModelStatus() != highspy.HighsModelStatus.kSolutionLimit:
            return super().findSolutionValues(lp)
        values = list(h.getSolution().col_value)
        for var in lp.variables():
            var.varValue = values[var.index]
        if h.getInfo().primal_solution_status == 2:
            return pulp.LpStatusOptimal, pulp.LpSolutionIntegerFeasible
        return pulp.LpStatusNotSolved, pulp.LpSolutionNoSolutionFound

    def callSolver(self, lp) -> None:  # noqa: N802 (PuLP's name)
        highs = lp.solverModel
        index, value = [], []
        for var in lp.variables():
            if var.name in self.start:
                index.append(var.index)
                value.append(float(self.start[var.name]))
        if index:
            highs.setSolution(len(index), np.array(index, dtype=np.int32), np.array(value))
        highs.HandleUserInterrupt = True  # lets cancelSolve() stop it
        if self.deadline is not None:  # the limit from the moment HiGHS starts: PuLP's passing
            # the model over (seconds on a large one) is part of the solve's time
            until, least = self.deadline
            highs.setOptionValue("time_limit", max(until - time.perf_counter(), least))
        highs.startSolve()
        try:
            finished = False
            while not finished:  # short waits, so that a signal is seen within 0.1 s
                finished, _ = highs.wait(0.1)
        except KeyboardInterrupt:  # Ctrl-C, or SIGTERM (solver.interrupt.Terminated)
            highs.cancelSolve()
            highs.joinSolve()
            raise


def make_solver(cfg: ScheduleConfig, limit: float, start: dict[str, float], deadline=None):
    """The solver of ``cfg`` with the time limit ``limit`` [s]; HiGHS also takes ``deadline``
    (see :class:`HiGHS`)."""
    if cfg.solver == "highs":
        _silence_highs_banner()
        # binaries integral to 1e-9 (HiGHS's default 1e-6, times a big-M of hundreds of seconds,
        # let a box be passed a millisecond early, and its rounded order then failed)
        # one thread and a fixed seed: HiGHS then takes the same path on the same model, so that
        # the same numbers give the same timetable (a solve stopped by the time limit still
        # depends on the machine's speed: docs/determinism.md)
        nodes = {"mip_max_nodes": cfg.node_limit} if cfg.node_limit else {}
        return HiGHS(
            start, deadline, msg=False, timeLimit=limit, gapRel=cfg.mip_gap, threads=1, random_seed=0,
            mip_feasibility_tolerance=1e-9, **nodes,
        )
    with warnings.catch_warnings():
        # PuLP 3.3 deprecates its bundled CBC for PuLP 4; it is still the one CBC that
        # installs with PuLP alone, so keep it and keep the warning out of the user's way.
        warnings.simplefilter("ignore", DeprecationWarning)
        return pulp.PULP_CBC_CMD(msg=False, timeLimit=limit, gapRel=cfg.mip_gap, threads=1)


def _silence_highs_banner() -> None:
    """HiGHS prints a copyright banner on stdout when its first instance is built, whatever the
    options; build that first instance with file descriptor 1 pointed at /dev/null."""
    global _BANNER_DONE
    if _BANNER_DONE:
        return
    import os
    import sys

    import highspy

    sys.stdout.flush()
    saved = os.dup(1)
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            highspy.Highs()
    finally:
        os.dup2(saved, 1)
        os.close(saved)
    _BANNER_DONE = True


def solve_status(model: pulp.LpProblem, solver: str) -> tuple[str, float]:
    """(status, best bound) after a solve."""
    if solver == "highs":
        import highspy

        h = model.solverModel
        ms = h.getModelStatus()
        info = h.getInfo()
        has_solution = info.primal_solution_status == 2
        bound = float(info.mip_dual_bound) if info.mip_node_count >= 0 else math.nan
        if ms == highspy.HighsModelStatus.kOptimal:
            return "optimal", bound
        if ms in (highspy.HighsModelStatus.kInfeasible, highspy.HighsModelStatus.kUnboundedOrInfeasible):
            return "infeasible", math.nan
        if ms == highspy.HighsModelStatus.kTimeLimit:
            return ("time_limit" if has_solution else "no_solution"), bound
        if ms == highspy.HighsModelStatus.kSolutionLimit:  # mip_max_nodes
            return ("node_limit" if has_solution else "no_solution"), bound
        return ("feasible" if has_solution else "no_solution"), bound
    status = pulp.LpStatus[model.status]
    if model.sol_status == pulp.LpSolutionOptimal:
        return "optimal", math.nan
    if model.sol_status == pulp.LpSolutionIntegerFeasible:
        return "time_limit", math.nan
    if status == "Infeasible":
        return "infeasible", math.nan
    return "no_solution", math.nan


def stopped_at(model: pulp.LpProblem, solver: str) -> str:
    """The limit a search without a solution stopped at: ``node_limit`` or ``time_limit``."""
    if solver == "highs":
        import highspy

        if model.solverModel.getModelStatus() == highspy.HighsModelStatus.kSolutionLimit:
            return "node_limit"
    return "time_limit"


def solver_said(model: pulp.LpProblem, solver: str) -> str:
    """The solver's own word for how a solve ended, for messages."""
    if solver == "highs":
        h = model.solverModel
        return str(h.modelStatusToString(h.getModelStatus()))
    return pulp.LpStatus[model.status]
