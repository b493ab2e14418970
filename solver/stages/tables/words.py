"""The tables' words in both languages, and the cell formats (numbers, counts, ranges)."""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

from ...scenario import objective_weights
from .model import DASH, Table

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
    "Own-path time": "自身路径用时",
    "Delay of the smooth flights": "光滑飞行的延迟",
    "Largest jerk over j_max": "最大加加速度/上限",
    "Not smoothed": "未平滑的原因",
    "Plant": "被控对象",
    "rigid-body quadrotor": "刚体四旋翼",
    "Time with a rotor saturated": "旋翼饱和时间占比",
    "Worst drone's time with a rotor saturated": "最差无人机的旋翼饱和时间占比",
    "Largest tilt": "最大倾角",
    "Largest body rate": "最大机体角速度",
    "Largest thrust over the maximum": "最大推力/推力上限",
    "Makespan over own-path time": "完工时间/自身路径用时",
    "Lower bound": "下界",
    "Makespan over bound": "完工时间/下界",
    "Makespan (trajectories)": "完工时间(光滑轨迹)",
    "Time stretch": "时间伸缩系数",
    "Flown makespan over bound": "实飞完工时间/下界",
    "Baseline makespan": "基线完工时间",
    "Timetable over the baseline": "时刻表完工时间/基线",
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
    "Runs per margin round": "每轮裕量迭代的仿真次数",
    "Violation probability at most (95% confidence)": "违例概率上界（95% 置信）",
    "Makespan without buffers": "无缓冲时的完工时间",
    "Makespan cost of the buffers": "缓冲带来的完工时间增加",
    "Clean runs for a claim of the target": "证明达到目标所需的无违例次数",
    "Validation runs of the margins": "裕量的验证仿真次数",
    "Validation runs that breach": "验证仿真中的违例次数",
    "Validated violation probability at most (95% confidence)": "验证所得违例概率上界(95%置信度)",
    "validation": "验证",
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
    "node_limit": "达到节点上限",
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


class Words:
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


def value_range(values: Sequence[float], decimals: int = 1) -> str:
    lo, hi = min(values), max(values)
    return num(lo, decimals) if lo == hi else f"{num(lo, decimals)}-{num(hi, decimals)}"


def kv_table(
    name: str, title: str, w: Words, items: list[tuple[str, str, str, str]], volatile=False
) -> Table:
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


def strategy_words(name: str, w: Words) -> str:
    return STRATEGY_ZH.get(name, name) if w.lang == "zh" else name


def objective_words(objective: str, w: Words) -> str:
    """``makespan`` -> "makespan"; ``makespan:1,total_time:0.1`` -> "makespan + 0.1 x total flight time"."""
    weights = objective_weights(objective, "objective")
    parts = []
    for name, weight in weights.items():
        word = w(OBJECTIVE_WORDS[name])
        parts.append(word if weight == 1 else f"{weight:g} x {word}")
    return " + ".join(parts)
