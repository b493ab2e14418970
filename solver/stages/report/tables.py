"""Stage ``tables``: the result tables of a run, each as CSV, LaTeX (booktabs) and Markdown.

Every table is built once as a :class:`Table` of formatted cells (units in the headers, numbers
rounded to what the quantity deserves) and the three formats are written from that one object by
:func:`to_csv`, :func:`to_latex` and :func:`to_markdown`. The report quotes numbers only from
these cells (through :attr:`TableSet.facts`), so the text and the tables cannot disagree.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import pandas as pd

from ...scenario import Scenario, objective_weights
from ...study_block import label_key, sweep_name
from ..conflicts import ConflictSet
from ..fidelity import FidelityResult
from ..paths import PathSet
from ..safety import SafetyResult, clopper_pearson
from ..schedule import ScheduleResult
from ..sensitivity import SensitivityResult
from ..study import StudyResult
from ..trajectory import TrajectorySet

DASH = "-"
"""The cell of a missing or undefined value."""


@dataclass(frozen=True)
class TablesConfig:
    """Settings of the ``tables`` stage."""

    lang: Literal["en", "zh"] = "en"
    """Language of titles and headers (``--lang`` sets it with the report's)."""


@dataclass(frozen=True)
class Table:
    """One result table: formatted cells with units in the headers."""

    name: str
    """File stem (``tables/<name>.csv``) and key in the report."""
    title: str
    """Caption, in the table language."""
    header: tuple[str, ...]
    """Column headings, with units like ``Length [m]``."""
    rows: tuple[tuple[str, ...], ...]
    """Formatted cells; ``-`` for missing values."""
    align: str
    """One ``l`` or ``r`` per column."""
    volatile: bool = False
    """True when a column holds wall times (not reproducible byte for byte)."""
    keys: tuple[str, ...] = ()
    """For quantity/value tables: a stable key per row (the report's ``facts``)."""

    def __post_init__(self) -> None:
        if len(self.align) != len(self.header) or any(len(r) != len(self.header) for r in self.rows):
            raise ValueError(f"Table {self.name}: every row and the alignment need {len(self.header)} cells")
        if self.keys and len(self.keys) != len(self.rows):
            raise ValueError(f"Table {self.name}: one key per row")

    @property
    def frame(self) -> pd.DataFrame:
        """The cells as a DataFrame of text."""
        return pd.DataFrame(list(self.rows), columns=list(self.header))

    def value(self, key: str) -> str:
        """The value cell of the row with ``key`` (quantity/value tables)."""
        return self.rows[self.keys.index(key)][1]


@dataclass(frozen=True)
class TableSet:
    """Output of the ``tables`` stage: the tables in report order."""

    tables: tuple[Table, ...]
    lang: str
    codes: dict[str, str] = field(default_factory=dict)
    """Untranslated words the templates branch on: ``schedule_status`` (``optimal``,
    ``time_limit``, ...), ``strategy``, ``objective``, ``nees_consistent`` (``yes`` when the
    mean NEES lies inside its 95% band)."""

    def __getitem__(self, name: str) -> Table:
        for t in self.tables:
            if t.name == name:
                return t
        raise KeyError(name)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tables)

    @property
    def facts(self) -> dict[str, str]:
        """Key -> formatted value of every quantity/value row, each with its unit."""
        out: dict[str, str] = {}
        for t in self.tables:
            for key, row in zip(t.keys, t.rows):
                out[f"{t.name}.{key}"] = row[1]
                if key not in out:
                    out[key] = row[1]
        return out


# ----------------------------------------------------------------------------------------------
# Words
# ----------------------------------------------------------------------------------------------

ZH: dict[str, str] = {
    "Scenario": "场景概况",
    "Paths": "各无人机路径",
    "Conflict boxes": "冲突区域",
    "Schedule": "调度时刻表",
    "Solver statistics": "求解统计",
    "Trajectories": "轨迹统计",
    "Verification": "安全与约束校验",
    "Closed-loop fidelity": "闭环仿真评估",
    "Strategy comparison": "调度策略对比",
    "Sensitivity": "灵敏度分析",
    "Key results": "主要结果",
    "Quantity": "指标",
    "Value": "数值",
    "Unit": "单位",
    "Drone": "无人机",
    "Pair": "无人机对",
    "Box": "编号",
    "Check": "校验项",
    "Limit": "限值",
    "Timetable": "时刻表",
    "Trajectory": "轨迹",
    "Closed loop": "闭环",
    "Strategy": "策略",
    "Status": "状态",
    "Parameter": "参数",
    "Reason": "原因",
    "First": "先行",
    "Method": "方法",
    "Straight line": "直线距离",
    "Grid path": "栅格路径",
    "Shortened": "优化后路径",
    "Waypoints": "航点数",
    "Expansions": "扩展节点数",
    "Arc on i": "i 的弧长区间",
    "Arc on j": "j 的弧长区间",
    "Least distance": "最近距离",
    "Departure": "起飞",
    "Arrival": "到达",
    "Flight": "飞行时间",
    "Least time": "最短时间",
    "Delay": "延误",
    "Waiting": "等待",
    "Pieces": "分段数",
    "Snap cost": "snap 代价",
    "Makespan": "完工时间",
    "Bound": "下界",
    "Total time": "总飞行时间",
    "Boxes": "冲突区域数",
    "Least separation": "最小间距",
    "Least clearance": "最小避障距离",
    "Solve time": "求解时间",
    "Separation violations": "间隔违规次数",
    "Dimension": "维度",
    "World": "空间范围",
    "Grid resolution": "栅格分辨率",
    "Grid cells": "栅格数",
    "Drones": "无人机数",
    "Obstacles": "障碍物",
    "Obstacle clearance": "避障安全距离",
    "Separation": "机间安全距离",
    "Speed limits": "速度上限",
    "Acceleration limits": "加速度上限",
    "Objective": "优化目标",
    "none": "无",
    "boxes": "长方体",
    "box": "长方体",
    "cylinders": "圆柱",
    "cylinder": "圆柱",
    "spheres": "球",
    "sphere": "球",
    "separation": "机间距离",
    "line_of_sight": "视线",
    "Answers under each objective": "各优化目标下的解答",
    "Key figures of the answers": "解答的关键数值",
    "Question": "问题",
    "Side": "绕行方向",
    "left": "左侧",
    "right": "右侧",
    "straight": "直行",
    "Path length": "路径长度",
    "Hold": "等待时间",
    "Where the answer changes": "答案改变的临界值",
    "Between": "区间",
    "Answer below": "临界值以下的答案",
    "Answer above": "临界值以上的答案",
    "first": "先到",
    "last": "后到",
    "gives way": "让行",
    "hold": "等待",
    "the answer over the sweep": "参数扫描下的答案",
    "first to land": "先到者",
    "last arrival": "后到者到达时刻",
    "drone giving way": "让行无人机",
    "its hold": "让行等待时间",
    "path it adds while holding": "等待折合的航程",
    "routes ridden further": "沿圆多飞的无人机",
    "Beyond shortest": "超出最短路线",
    "answer": "答案",
    "no solution": "无解",
    "clearance": "避障距离",
    "Speed ratio": "速度比",
    "Acceleration ratio": "加速度比",
    "Violations": "违例数",
    "Total path length": "路径总长",
    "Conflicting pairs": "冲突无人机对",
    "Makespan (timetable)": "完工时间(时刻表)",
    "Makespan lower bound": "完工时间下界",
    "Makespan over bound": "完工时间/下界",
    "Makespan (trajectories)": "完工时间(光滑轨迹)",
    "Time stretch": "时间伸缩系数",
    "Flown makespan over bound": "实飞完工时间/下界",
    "Baseline makespan": "基线完工时间",
    "Flown makespan over the baseline": "实飞完工时间/基线",
    "Late start": "推迟起飞",
    "Holds": "途中等待次数",
    "Held": "途中等待时间",
    "Tracking RMSE": "跟踪均方根误差",
    "Estimation RMSE": "估计均方根误差",
    "Mean NEES": "平均 NEES",
    "Violation probability": "违例概率",
    "Runs": "仿真次数",
    "Controller / estimator": "控制器 / 估计器",
    "Tracking error p95": "跟踪误差 95% 分位",
    "Tracking error max": "最大跟踪误差",
    "NEES 95% band": "NEES 95% 置信带",
    "NEES inside band": "NEES 落在置信带内比例",
    "Separation margin p95": "间距裕量 95% 分位",
    "Violation probability 95% interval": "违例概率 95% 置信区间",
    "Clearance buffer": "避障缓冲",
    "Separation buffer": "间距缓冲",
    "Target violation probability": "目标违例概率",
    "Margin rounds": "裕量迭代轮次",
    "Makespan without buffers": "无缓冲时的完工时间",
    "Makespan cost of the buffers": "缓冲带来的完工时间增加",
    "Clean runs for a claim of the target": "证明达到目标所需的无违例次数",
    "Round": "轮次",
    "Breaching runs": "违例次数",
    "Clearance / separation": "避障 / 间距",
    "95% interval": "95% 置信区间",
    "plan": "规划",
    "Clearance margin p95": "避障裕量 95% 分位",
    "Solver": "求解器",
    "Objective value": "目标函数值",
    "Best bound": "最优界",
    "Gap": "间隙",
    "Variables": "变量数",
    "Binaries": "0-1 变量数",
    "Constraints": "约束数",
    "MILP solve time": "MILP 求解时间",
    "Trajectory QPs": "轨迹 QP 数",
    "Repair rounds": "修复轮数",
    "Trajectory QPs stopped at the iteration limit": "达到迭代上限而停止的轨迹 QP",
    "MPC steps": "MPC 步数",
    "MPC solve median": "MPC 求解时间中位数",
    "MPC solve max": "MPC 最大求解时间",
    "Shortening": "缩短",
    "optimal": "最优",
    "feasible": "可行",
    "time_limit": "达到时限",
    "infeasible": "不可行",
    "not_found": "未找到方案",
    "no_path": "无路径",
    "unverified": "未通过校验",
    "makespan": "完工时间",
    "total flight time": "总飞行时间",
    "sum of arrival times": "到达时刻之和",
    "first arrival": "最早到达时刻",
    "Path total": "路径总长",
    "off": "未运行",
    "ok": "求解成功",
    "error": "出错",
    "Parameter sweep": "参数扫描",
}


class _Words:
    def __init__(self, lang: str) -> None:
        self.lang = lang

    def __call__(self, text: str) -> str:
        return ZH.get(text, text) if self.lang == "zh" else text

    def head(self, text: str, unit: str = "") -> str:
        return f"{self(text)} [{unit}]" if unit else self(text)


def num(x: Any, decimals: int = 2) -> str:
    """``x`` rounded to ``decimals``; ``-`` for None, NaN and infinities."""
    if x is None:
        return DASH
    x = float(x)
    if not math.isfinite(x):
        return DASH
    text = f"{x:.{decimals}f}"
    return "0" + text[2:] if text.startswith("-0") and float(text) == 0 else text


def count(x: Any) -> str:
    return DASH if x is None or (isinstance(x, float) and not math.isfinite(x)) else str(int(x))


def _range(values: Sequence[float], decimals: int = 1) -> str:
    lo, hi = min(values), max(values)
    return num(lo, decimals) if lo == hi else f"{num(lo, decimals)}-{num(hi, decimals)}"


def _kv(name: str, title: str, w: _Words, items: list[tuple[str, str, str, str]], volatile=False) -> Table:
    """A quantity/value table from ``(key, quantity, value, unit)`` rows."""
    return Table(
        name=name,
        title=w(title),
        header=(w("Quantity"), w("Value"), w("Unit")),
        rows=tuple((w(q), v, u) for _, q, v, u in items),
        align="lrl",
        volatile=volatile,
        keys=tuple(k for k, _, _, _ in items),
    )


# ----------------------------------------------------------------------------------------------
# The tables
# ----------------------------------------------------------------------------------------------


def make_tables(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    schedule: ScheduleResult,
    trajectory: TrajectorySet,
    fidelity: FidelityResult,
    sensitivity: SensitivityResult,
    cfg: TablesConfig,
    trajectory_stats: pd.DataFrame,
    study: StudyResult | None = None,
    safety: SafetyResult | None = None,
) -> TableSet:
    """Every result table of a run, in report order.

    ``trajectory_stats`` is the per-drone frame of
    :func:`solver.artifacts.trajectory_stats` (sampled speed and acceleration ratios).
    """
    w = _Words(cfg.lang)
    tables = [
        _scenario_table(scenario, w),
        _paths_table(scenario, paths.chosen(schedule.routes), w),
        _conflicts_table(conflicts, schedule, w),
        _schedule_table(schedule, w),
        _trajectory_table(trajectory_stats, w),
        _verification_table(scenario, schedule, trajectory, fidelity, w, safety),
        _fidelity_table(fidelity, w, safety),
        *([_safety_table(safety, w)] if safety is not None and safety.rounds else []),
        _strategies_table(schedule, w),
        _sensitivity_table(sensitivity, w),
        _solver_table(schedule, trajectory, fidelity, w),
    ]
    tables.insert(
        0,
        _results_table(scenario, paths.chosen(schedule.routes), conflicts, schedule, trajectory, fidelity, w),
    )
    if study is not None and not study.empty:
        tables += _study_tables(scenario, study, w)
    m = fidelity.metrics
    consistent = m["nees_lower_95"] <= m["nees_mean"] <= m["nees_upper_95"]
    motions = {d.motion for d in scenario.drones}
    codes = {
        "nees_consistent": "yes" if consistent else "no",
        "schedule_status": schedule.stats.status,
        "strategy": schedule.stats.strategy,
        "objective": scenario.objective,
        "motion": motions.pop() if len(motions) == 1 else "mixed",
        "couplings": "yes" if scenario.couplings else "no",
        "study": "yes" if study is not None and not study.empty else "no",
        "routes": "yes" if paths.alternatives else "no",
        "flight": "topp" if any(d.method in ("topp", "corners") for d in trajectory.drones) else "minsnap",
        "rerouted": "yes" if np.any(np.asarray(schedule.routes) != 0) else "no",
        "margin": safety.mode if safety is not None else "off",
        "margin_met": "-" if safety is None or safety.met is None else "yes" if safety.met else "no",
        "buffered": "yes" if safety is not None and (safety.clearance_buffer or safety.separation_buffer)
        else "no",
    }
    return TableSet(tuple(tables), cfg.lang, codes)


def _scenario_table(s: Scenario, w: _Words) -> Table:
    dim = s.dimension
    extent = " x ".join(num(hi - lo, 0) for lo, hi in zip(s.bounds_min[:dim], s.bounds_max[:dim]))
    kinds: dict[str, int] = {}
    for o in s.obstacles:
        kinds[o.kind] = kinds.get(o.kind, 0) + 1
    plural = {"box": "boxes", "cylinder": "cylinders", "sphere": "spheres"}
    obstacles = ", ".join(f"{n} {w(plural[k] if n > 1 else k)}" for k, n in kinds.items()) or w("none")
    cells = 1
    for lo, hi in zip(s.bounds_min[:dim], s.bounds_max[:dim]):
        cells *= max(1, int((hi - lo) // s.resolution))
    return _kv(
        "scenario",
        "Scenario",
        w,
        [
            ("dimension", "Dimension", f"{dim}D", ""),
            ("world", "World", extent, "m"),
            ("resolution", "Grid resolution", num(s.resolution, 1), "m"),
            ("cells", "Grid cells", f"{cells:,}", ""),
            ("drones", "Drones", str(len(s.drones)), ""),
            ("obstacles", "Obstacles", obstacles, ""),
            ("clearance", "Obstacle clearance", num(s.obstacle_clearance, 1), "m"),
            ("separation", "Separation", num(s.separation, 1), "m"),
            ("v_max", "Speed limits", _range([d.v_max for d in s.drones]), "m/s"),
            ("a_max", "Acceleration limits", _range([d.a_max for d in s.drones]), "m/s²"),
            ("objective", "Objective", objective_words(s.objective, w), ""),
        ],
    )


OBJECTIVE_WORDS = {
    "makespan": "makespan",
    "total_time": "total flight time",
    "sum_of_arrivals": "sum of arrival times",
    "first_arrival": "first arrival",
}
STRATEGY_ZH = {
    "milp": "混合整数规划",
    "prioritized": "优先级",
    "baseline": "基线(拐角停、推迟起飞)",
    "none": "无协调",
}


def strategy_words(name: str, w: _Words) -> str:
    return STRATEGY_ZH.get(name, name) if w.lang == "zh" else name


def objective_words(objective: str, w: _Words) -> str:
    """``makespan`` -> "makespan"; ``makespan:1,total_time:0.1`` -> "makespan + 0.1 x total flight time"."""
    weights = objective_weights(objective, "objective")
    parts = []
    for name, weight in weights.items():
        word = w(OBJECTIVE_WORDS[name])
        parts.append(word if weight == 1 else f"{weight:g} x {word}")
    return " + ".join(parts)


def _paths_table(s: Scenario, p: PathSet, w: _Words) -> Table:
    rows = []
    for k, d in enumerate(s.drones):
        straight = float(np.linalg.norm(d.goal - d.start))
        rows.append(
            (
                d.id,
                num(straight, 1),
                num(p.raw_lengths[k], 1),
                num(p.lengths[k], 1),
                num(100 * (1 - p.lengths[k] / p.raw_lengths[k]) if p.raw_lengths[k] > 0 else 0, 1),
                str(len(p.waypoints[k])),
                str(int(p.expansions[k])),
            )
        )
    return Table(
        "paths",
        w("Paths"),
        (
            w("Drone"),
            w.head("Straight line", "m"),
            w.head("Grid path", "m"),
            w.head("Shortened", "m"),
            w.head("Shortening", "%"),
            w("Waypoints"),
            w("Expansions"),
        ),
        tuple(rows),
        "lrrrrrr",
    )


def _conflicts_table(c: ConflictSet, sched: ScheduleResult, w: _Words) -> Table:
    """One row per separation box and one per line-of-sight region (its boxes share one order),
    on the routes the schedule chose."""
    rows = []
    keep = c.on_routes(sched.routes)
    done: set[int] = set()
    for k in np.flatnonzero(keep):
        i, j = (int(x) for x in c.pairs[k])
        first = sched.box_first[k] if k < len(sched.box_first) else 0
        who = c.drone_ids[i] if first == 1 else c.drone_ids[j] if first == -1 else DASH
        box, a, b, dist = str(k), c.a[k], c.b[k], num(c.min_distance[k], 2)
        if c.reason[k] == "line_of_sight":
            g = int(c.group[k])
            if g in done:
                continue
            done.add(g)
            mine = keep & (c.group == g)
            box = f"{k}+{int(mine.sum()) - 1}"
            a = (c.a[mine, 0].min(), c.a[mine, 1].max())
            b = (c.b[mine, 0].min(), c.b[mine, 1].max())
            dist = DASH
        rows.append(
            (
                f"{c.drone_ids[i]}-{c.drone_ids[j]}",
                box,
                f"{num(a[0], 1)}-{num(a[1], 1)}",
                f"{num(b[0], 1)}-{num(b[1], 1)}",
                dist,
                w(c.reason[k]),
                who,
            )
        )
    return Table(
        "conflicts",
        w("Conflict boxes"),
        (
            w("Pair"),
            w("Box"),
            w.head("Arc on i", "m"),
            w.head("Arc on j", "m"),
            w.head("Least distance", "m"),
            w("Reason"),
            w("First"),
        ),
        tuple(rows),
        "lrrrrll",
    )


def _schedule_table(r: ScheduleResult, w: _Words) -> Table:
    """Per drone: departure, arrival, flight, its time-optimal flight alone, the delay against it
    (1.0 / 0 for most: no stretch is shared), how much of it is a later start and how much the
    holds on the way (dips and stops, :mod:`solver.stages.holds`)."""
    tt = r.timetable
    rows = []
    for k, d in enumerate(tt.drone_ids):
        dep, arr = float(tt.t[k][0]), float(tt.t[k][-1])
        flight = arr - dep
        plan = r.plans[k] if r.plans else None
        holds = plan.holds if plan is not None else ()
        rows.append(
            (
                d,
                num(dep),
                num(arr),
                num(flight),
                num(r.lower_bounds[k]),
                num(arr - (r.earliest[k] + r.lower_bounds[k])),
                num(dep - r.earliest[k]),
                str(len(holds)),
                num(sum(h.loss for h in holds)),
            )
        )
    return Table(
        "schedule",
        w("Schedule"),
        (
            w("Drone"),
            w.head("Departure", "s"),
            w.head("Arrival", "s"),
            w.head("Flight", "s"),
            w.head("Least time", "s"),
            w.head("Delay", "s"),
            w.head("Late start", "s"),
            w("Holds"),
            w.head("Held", "s"),
        ),
        tuple(rows),
        "lrrrrrrrr",
    )


def _trajectory_table(stats: pd.DataFrame, w: _Words) -> Table:
    rows = tuple(
        (
            str(r.drone),
            num(r.departure_s),
            num(r.arrival_s),
            str(int(r.pieces)),
            num(r.max_speed_ratio, 3),
            num(r.max_accel_ratio, 3),
            f"{float(r.snap_cost):.3g}",
            str(r.method),
        )
        for r in stats.itertuples()
    )
    return Table(
        "trajectory",
        w("Trajectories"),
        (
            w("Drone"),
            w.head("Departure", "s"),
            w.head("Arrival", "s"),
            w("Pieces"),
            "max |v|/v_max",
            "max |a|/a_max",
            w("Snap cost"),
            w("Method"),
        ),
        rows,
        "lrrrrrrl",
    )


def _verification_table(
    s: Scenario,
    sched: ScheduleResult,
    traj: TrajectorySet,
    fid: FidelityResult,
    w: _Words,
    safety: SafetyResult | None = None,
) -> Table:
    vs, vt, m = sched.verification, traj.verification, fid.metrics
    closed_violations = m.get("separation_violations", 0) + m.get("clearance_violations", 0)
    b_s = safety.separation_buffer if safety is not None else 0.0
    b_c = safety.clearance_buffer if safety is not None else 0.0

    def limit(value: float, buffer: float) -> str:
        text = ">= " + num(value, 2)
        return text + f" ({w('plan')} {num(value + buffer, 2)})" if buffer else text

    rows = (
        (w.head("Least separation", "m"), limit(s.separation, b_s), num(vs.min_separation),
         num(vt.min_separation), num(m.get("min_separation_m"))),
        (w.head("Least clearance", "m"), limit(s.obstacle_clearance, b_c), num(vs.min_clearance),
         num(vt.min_clearance), num(m.get("min_clearance_m"))),
        ("max |v|/v_max", "<= 1", num(vs.max_speed_ratio, 3), num(vt.max_speed_ratio, 3),
         num(m.get("max_speed_ratio"), 3)),
        ("max |a|/a_max", "<= 1", DASH, num(vt.max_accel_ratio, 3), DASH),
        (w("Violations"), "0", str(len(vs.violations)), str(len(vt.violations)), str(int(closed_violations))),
    )
    return Table(
        "verification",
        w("Verification"),
        (w("Check"), w("Limit"), w("Timetable"), w("Trajectory"), w("Closed loop")),
        rows,
        "lrrrr",
    )


def _fidelity_table(f: FidelityResult, w: _Words, safety: SafetyResult | None = None) -> Table:
    m = f.metrics
    runs, p = int(m["runs"]), float(m["violation_probability"])
    lo, hi = clopper_pearson(int(round(p * runs)), runs) if runs else (math.nan, math.nan)
    extra: list[tuple[str, str, str, str]] = [
        ("violation_interval", "Violation probability 95% interval",
         f"{num(100 * lo, 1)}-{num(100 * hi, 1)}", "%"),
    ]
    if safety is not None:
        extra += [
            ("clearance_buffer", "Clearance buffer", num(safety.clearance_buffer, 2), "m"),
            ("separation_buffer", "Separation buffer", num(safety.separation_buffer, 2), "m"),
        ]
        if safety.rounds:
            free = safety.rounds[0].makespan
            last = safety.rounds[-1].makespan
            extra += [
                ("target_violation", "Target violation probability", num(100 * safety.target, 0), "%"),
                ("margin_rounds", "Margin rounds", str(len(safety.rounds)), ""),
                ("makespan_unbuffered", "Makespan without buffers", num(free), "s"),
                ("buffer_cost", "Makespan cost of the buffers", num(100 * (last / free - 1.0), 1), "%"),
            ]
        claim = str(safety.runs_for_claim)
        extra.append(("runs_for_claim", "Clean runs for a claim of the target", claim, ""))
    return _kv(
        "fidelity",
        "Closed-loop fidelity",
        w,
        [
            ("runs", "Runs", str(m["runs"]), ""),
            ("loop", "Controller / estimator", f"{m['controller'].upper()} / {m['estimator'].upper()}", ""),
            ("tracking_rmse", "Tracking RMSE", num(m["tracking_rmse_m"], 3), "m"),
            ("tracking_p95", "Tracking error p95", num(m["tracking_p95_m"], 3), "m"),
            ("tracking_max", "Tracking error max", num(m["tracking_max_m"], 3), "m"),
            ("estimation_rmse", "Estimation RMSE", num(m["estimation_rmse_m"], 3), "m"),
            ("nees_mean", "Mean NEES", num(m["nees_mean"], 2), f"dof {m['nees_dof']}"),
            ("nees_band", "NEES 95% band", f"{num(m['nees_lower_95'])}-{num(m['nees_upper_95'])}", ""),
            ("nees_inside", "NEES inside band", num(100 * m["nees_inside_fraction"], 1), "%"),
            ("min_separation", "Least separation", num(m.get("min_separation_m")), "m"),
            ("min_clearance", "Least clearance", num(m.get("min_clearance_m")), "m"),
            ("violation_probability", "Violation probability", num(100 * m["violation_probability"], 0), "%"),
            ("separation_margin", "Separation margin p95", num(m.get("separation_margin_p95_m"), 3), "m"),
            ("clearance_margin", "Clearance margin p95", num(m.get("clearance_margin_p95_m"), 3), "m"),
            *extra,
        ],
    )


def _safety_table(r: SafetyResult, w: _Words) -> Table:
    rows = tuple(
        (
            str(x.round),
            num(x.clearance_buffer),
            num(x.separation_buffer),
            f"{x.violating_runs}/{x.runs}",
            f"{x.clearance_runs} / {x.separation_runs}",
            num(100 * x.probability, 0),
            f"{num(100 * x.ci_low, 1)}-{num(100 * x.ci_high, 1)}",
            num(x.makespan),
        )
        for x in r.rounds
    )
    return Table(
        "safety",
        w("Margin rounds"),
        (
            w("Round"),
            w.head("Clearance buffer", "m"),
            w.head("Separation buffer", "m"),
            w("Breaching runs"),
            w("Clearance / separation"),
            w.head("Violation probability", "%"),
            w.head("95% interval", "%"),
            w.head("Makespan", "s"),
        ),
        rows,
        "rrrrrrrr",
    )


def _strategies_table(r: ScheduleResult, w: _Words) -> Table:
    rows = tuple(
        (
            strategy_words(row.strategy, w),
            num(row.makespan),
            num(row.total_time),
            num(row.delay_over_bound),
            str(row.separation_violations),
            num(row.min_separation),
            num(row.solve_time_s, 3),
            w(row.status),
        )
        for row in r.comparison
    )
    return Table(
        "strategies",
        w("Strategy comparison"),
        (
            w("Strategy"),
            w.head("Makespan", "s"),
            w.head("Total time", "s"),
            w.head("Delay", "s"),
            w("Separation violations"),
            w.head("Least separation", "m"),
            w.head("Solve time", "s"),
            w("Status"),
        ),
        rows,
        "lrrrrrrl",
        volatile=True,
    )


def _sensitivity_table(r: SensitivityResult, w: _Words) -> Table:
    rows = tuple(
        (
            str(x.parameter),
            str(x.value),
            w(str(x.status)),
            num(x.makespan_s),
            num(x.bound_s),
            num(x.delay_s),
            num(x.total_time_s),
            count(x.boxes),
            num(x.min_separation_m),
        )
        for x in r.table.itertuples()
    )
    return Table(
        "sensitivity",
        w("Sensitivity"),
        (
            w("Parameter"),
            w("Value"),
            w("Status"),
            w.head("Makespan", "s"),
            w.head("Bound", "s"),
            w.head("Delay", "s"),
            w.head("Total time", "s"),
            w("Boxes"),
            w.head("Least separation", "m"),
        ),
        rows,
        "llrrrrrrr",
    )


def _joined(names: list[str], w: _Words) -> str:
    """``A``, ``A and B``, ``A, B and C`` (Chinese: ``A、B``)."""
    if w.lang == "zh" or len(names) < 2:
        return "、".join(names)
    return ", ".join(names[:-1]) + " and " + names[-1]


def answer_text(text: str, w: _Words) -> str:
    """An answer of the study (``A gives way, A-B opposite sides``) in the table language."""
    if w.lang != "zh":
        return text
    for en, zh in (("none gives way", "无需让行"), (" gives way", " 让行"), ("opposite sides", "异侧绕行"),
                   ("same side", "同侧绕行"), ("no solution", "无解"), (", ", "，")):
        text = text.replace(en, zh)
    return text


def _study_tables(s: Scenario, st: StudyResult, w: _Words) -> list[Table]:
    """The study's answers (one row per objective and drone, plus their key figures), its
    thresholds, and one table per one-parameter sweep (the grid values)."""
    rows, items = [], []
    for r in st.answers.to_dict("records"):
        label = str(r["label"])
        objective = w(OBJECTIVE_WORDS.get(str(r["objective"]), str(r["objective"])))
        solved = r.get("status") in ("optimal", "feasible", "time_limit")
        for d in s.drones:
            rows.append(
                (
                    label,
                    objective,
                    d.id,
                    w(str(r.get(f"side_{d.id}", DASH))) if solved else DASH,
                    num(r.get(f"length_{d.id}"), 1) if solved else DASH,
                    num(r.get(f"bend_{d.id}", 0.0), 1) if solved else DASH,
                    num(r.get(f"hold_{d.id}"), 2) if solved else DASH,
                    num(r.get(f"arrival_{d.id}"), 2) if solved else DASH,
                )
            )
        key = label_key(label)
        giving = str(r.get("giving_way", "")) if solved else DASH

        cells = {
            "first_arrival": ("first arrival", num(r.get("first_arrival_s")), "s"),
            "first_drone": ("first to land", str(r.get("first_drone", DASH)), ""),
            "last_arrival": ("last arrival", num(r.get("last_arrival_s")), "s"),
            "giving_way": ("drone giving way", w("none") if giving == "none" else giving, ""),
            "hold": ("its hold", num(r.get("hold_s")), "s"),
            "added": ("path it adds while holding", num(r.get("added_m"), 1), "m"),
            "bent": ("routes ridden further", _joined(str(r.get("bent") or "").split(), w) or w("none"), ""),
        }
        for name, (quantity, value, unit) in cells.items():
            items.append((f"{key}.{name}", f"{label}: {w(quantity)}", value if solved else DASH, unit))
        answer = answer_text(str(r.get("answer", DASH)), w)
        items.append((f"{key}.answer", f"{label}: {w('answer')}", answer, ""))
    out = [
        Table(
            "study_answers",
            w("Answers under each objective"),
            (
                w("Question"), w("Objective"), w("Drone"), w("Side"), w.head("Path length", "m"),
                w.head("Beyond shortest", "m"), w.head("Hold", "s"), w.head("Arrival", "s"),
            ),
            tuple(rows),
            "lllrrrrr",
        ),
        _kv("study_summary", "Key figures of the answers", w, items),
    ]
    th = st.thresholds
    out.append(
        Table(
            "study_thresholds",
            w("Where the answer changes"),
            (
                w("Question"), w("Objective"), w("Parameter"), w("Between"), w("Answer below"),
                w("Answer above"),
            ),
            tuple(
                (
                    str(t["sweep"]),
                    w(OBJECTIVE_WORDS.get(str(t["objective"]), str(t["objective"]))),
                    str(t["parameter"]),
                    f"{_short(t['lo'])}-{_short(t['hi'])}",
                    answer_text(str(t["before"]), w),
                    answer_text(str(t["after"]), w),
                )
                for t in th.to_dict("records")
            ),
            "llllll",
        )
    )
    if not len(st.sweeps):
        return out
    for label in dict.fromkeys(st.sweeps["sweep"]):
        part = st.sweeps[(st.sweeps["sweep"] == label) & (~st.sweeps["refined"].astype(bool))]
        if "v2" in part and part["v2"].notna().any():
            continue  # a map: its figure carries it
        objectives = list(dict.fromkeys(part["objective"]))
        header = [str(part["p1"].iloc[0])]
        for o in objectives:
            name = st.labels.get(o, o)
            header += [
                f"{name} " + w.head("first", "s"), f"{name} " + w.head("last", "s"),
                f"{name} " + w("gives way"), f"{name} " + w.head("hold", "s"),
            ]
        body = []
        for v in dict.fromkeys(part["v1"]):
            cells = [_short(v)]
            for o in objectives:
                r = part[(part["v1"] == v) & (part["objective"] == o)].to_dict("records")[0]
                ok = r.get("status") in ("optimal", "feasible", "time_limit")
                giving = str(r.get("giving_way", DASH)) if ok else w("no solution")
                cells += [
                    num(r.get("first_arrival_s")) if ok else DASH,
                    num(r.get("last_arrival_s")) if ok else DASH,
                    w("none") if giving == "none" else giving,
                    num(r.get("hold_s")) if ok else DASH,
                ]
            body.append(tuple(cells))
        name = sweep_name(str(label))
        out.append(Table(name, f"{label}: " + w("the answer over the sweep"), tuple(header), tuple(body),
                         "r" * len(header)))
    return out


def _short(x: Any) -> str:
    """A sweep value: whole numbers without decimals, others to four significant decimals."""
    x = float(x)
    return str(int(round(x))) if abs(x - round(x)) < 1e-9 else f"{x:.4g}" if abs(x) < 1000 else f"{x:.1f}"


def _solver_table(sched: ScheduleResult, traj: TrajectorySet, f: FidelityResult, w: _Words) -> Table:
    st, m = sched.stats, f.metrics
    qp = sum(1 for d in traj.drones if d.method == "qp")
    return _kv(
        "solver",
        "Solver statistics",
        w,
        [
            ("strategy", "Strategy", strategy_words(st.strategy, w), ""),
            ("solver", "Solver", st.solver, ""),
            ("status", "Status", w(st.status), ""),
            ("objective", "Objective value", num(st.objective), "s"),
            ("best_bound", "Best bound", num(st.best_bound), "s"),
            ("gap", "Gap", f"{st.gap:.1e}" if math.isfinite(st.gap) else DASH, ""),
            ("variables", "Variables", str(st.variables), ""),
            ("binaries", "Binaries", str(st.binaries), ""),
            ("constraints", "Constraints", str(st.constraints), ""),
            ("milp_time", "MILP solve time", num(st.solve_time_s, 3), "s"),
            ("trajectory_qps", "Trajectory QPs", f"{qp} / {len(traj.drones)}", ""),
            ("repair_rounds", "Repair rounds", str(traj.repair_rounds), ""),
            ("qp_iteration_limits", "Trajectory QPs stopped at the iteration limit",
             str(sum(d.iteration_limits for d in traj.drones)), ""),
            ("mpc_steps", "MPC steps", str(m.get("mpc_steps", 0)), ""),
            ("mpc_median", "MPC solve median", num(m.get("mpc_solve_ms_median"), 3), "ms"),
            ("mpc_max", "MPC solve max", num(m.get("mpc_solve_ms_max"), 1), "ms"),
        ],
        volatile=True,
    )


def _results_table(
    s: Scenario,
    p: PathSet,
    c: ConflictSet,
    sched: ScheduleResult,
    traj: TrajectorySet,
    f: FidelityResult,
    w: _Words,
) -> Table:
    m = f.metrics
    makespan_traj = max(float(d.breaks[-1]) for d in traj.drones)
    pairs = len({(int(i), int(j)) for i, j in c.pairs})
    base = next((row.makespan for row in sched.comparison if row.strategy == "baseline"), math.nan)
    bound = sched.makespan_bound
    return _kv(
        "results",
        "Key results",
        w,
        [
            ("drones", "Drones", str(len(s.drones)), ""),
            ("obstacles", "Obstacles", str(len(s.obstacles)), ""),
            ("path_total", "Total path length", num(p.lengths.sum(), 1), "m"),
            ("boxes", "Boxes", str(len(c)), ""),
            ("pairs", "Conflicting pairs", str(pairs), ""),
            ("makespan", "Makespan (timetable)", num(sched.makespan), "s"),
            ("bound", "Makespan lower bound", num(sched.makespan_bound), "s"),
            ("ratio", "Makespan over bound", num(sched.makespan / sched.makespan_bound, 3), ""),
            ("makespan_trajectory", "Makespan (trajectories)", num(makespan_traj), "s"),
            ("ratio_trajectory", "Flown makespan over bound", num(makespan_traj / bound, 3), ""),
            ("baseline", "Baseline makespan", num(base), "s"),
            ("over_baseline", "Flown makespan over the baseline", num(makespan_traj / base, 3), ""),
            ("stretch", "Time stretch", num(traj.stretch, 3), ""),
            ("min_separation", "Least separation", num(traj.verification.min_separation), "m"),
            ("min_clearance", "Least clearance", num(traj.verification.min_clearance), "m"),
            ("tracking_rmse", "Tracking RMSE", num(m["tracking_rmse_m"], 3), "m"),
            ("nees_mean", "Mean NEES", num(m["nees_mean"], 2), ""),
            ("violation_probability", "Violation probability", num(100 * m["violation_probability"], 0), "%"),
        ],
    )


# ----------------------------------------------------------------------------------------------
# The three formats, from one Table
# ----------------------------------------------------------------------------------------------


def to_csv(table: Table) -> str:
    """CSV text (``\\n`` line ends), the headers as the first row."""
    return table.frame.to_csv(index=False, lineterminator="\n")


def _clip(table: Table, max_rows: int | None) -> tuple[list[tuple[str, ...]], int]:
    rows = list(table.rows)
    if max_rows is not None and len(rows) > max_rows:
        return rows[:max_rows], len(rows) - max_rows
    return rows, 0


def to_latex(table: Table, max_rows: int | None = None, more: str = "... {n} more rows") -> str:
    """A booktabs ``tabular`` (pandas' LaTeX writer, text escaped); at most ``max_rows`` rows,
    then a line saying how many were left out."""
    rows, left = _clip(table, max_rows)
    frame = pd.DataFrame(rows, columns=list(table.header))
    styler = frame.style.hide(axis="index").format(escape="latex").format_index(escape="latex", axis=1)
    text = styler.to_latex(hrules=True, column_format=table.align)
    if left:
        n = len(table.header)
        line = more.format(n=left, name=table.name).replace("%", r"\%").replace("_", r"\_")
        text = text.replace("\\bottomrule", f"\\multicolumn{{{n}}}{{l}}{{{line}}} \\\\\n\\bottomrule")
    return text


def to_markdown(table: Table, max_rows: int | None = None, more: str = "... {n} more rows") -> str:
    """A GitHub pipe table; numbers right-aligned; ``|`` escaped."""
    rows, left = _clip(table, max_rows)

    def cell(text: str) -> str:
        return text.replace("|", "\\|")

    sep = {"l": ":---", "r": "---:", "c": ":---:"}
    lines = ["| " + " | ".join(cell(h) for h in table.header) + " |"]
    lines.append("|" + "|".join(sep[a] for a in table.align) + "|")
    lines += ["| " + " | ".join(cell(c) for c in row) + " |" for row in rows]
    if left:
        lines.append("")
        lines.append(more.format(n=left, name=table.name))
    return "\n".join(lines) + "\n"


def sweep_table(frame: pd.DataFrame, params: list[str], lang: str = "en") -> Table:
    """The rows of a parameter sweep (``sweep/results.csv``) as a report table."""
    w = _Words(lang)
    has_traj = frame["trajectory_makespan_s"].notna().any()
    has_fid = frame["tracking_rmse_m"].notna().any()
    header = [*params, w("Status"), w.head("Makespan", "s"), w.head("Delay", "s"), w.head("Total time", "s"),
              w("Boxes"), w.head("Least separation", "m")]
    if has_traj:
        header.append(w.head("Makespan (trajectories)", "s"))
    if has_fid:
        header.append(w.head("Tracking RMSE", "m"))
    rows = []
    for r in frame.to_dict("records"):
        cells = [str(r[p]) for p in params]
        cells += [w(str(r["status"])), num(r["makespan_s"]), num(r["delay_s"]), num(r["total_time_s"]),
                  count(r["boxes"]), num(r["min_separation_m"])]
        if has_traj:
            cells.append(num(r["trajectory_makespan_s"]))
        if has_fid:
            cells.append(num(r["tracking_rmse_m"], 3))
        rows.append(tuple(cells))
    align = "l" * (len(params) + 1) + "r" * (len(header) - len(params) - 1)
    return Table("sweep", w("Parameter sweep"), tuple(header), tuple(rows), align)
