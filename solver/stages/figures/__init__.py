"""The ``figures`` stage: what a jury looks at first, drawn only from the saved artifacts of the
stages before.

Modules: :mod:`.plots` (the plan figures), :mod:`.closed_loop` (fidelity figures), :mod:`.study`
(the study's figures), :mod:`.sweep_plot` (a sweep's plots); they draw with
:mod:`solver.stages.drawing` (palette, sizes, fonts, Chinese labels, axes), which the animation
shares.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

from matplotlib.figure import Figure

from ...errors import ConfigError
from ...scenario import Scenario
from ...scenario.study_design import sweep_name
from ..conflicts import ConflictSet
from ..drawing.style import Labels, paper_style
from ..fidelity import FidelityResult
from ..paths import PathSet
from ..safety import SafetyResult
from ..schedule import ScheduleResult
from ..sensitivity import SensitivityResult
from ..study import StudyResult
from ..trajectory import TrajectorySet
from . import closed_loop, plots
from . import study as study_plots
from .config import FiguresConfig


@dataclass(frozen=True)
class FigureSet:
    """Output of the ``figures`` stage: figure name -> matplotlib figure (while computed) and the
    files written (when read back)."""

    names: tuple[str, ...]
    """Figure names, in drawing order (the file stem of each)."""
    captions: dict[str, str]
    """Name -> one-line caption (in the figure language)."""
    lang: str
    """Language the labels ended up in (``en`` when ``zh`` had no font)."""
    figures: dict[str, Figure] = field(default_factory=dict, compare=False)
    formats: tuple[str, ...] = ("pdf", "png")
    dpi: int = 200


CAPTIONS_EN = {
    "study_plans": "The verified plan under each objective of the study: every drone's flown path.",
    "study_sweep": "{label}: the answer as {p} varies (first and last arrival, the hold of the drone that "
    "gives way; dotted: where the answer changes).",
    "top_view": "Top view: obstacles with their clearance zones, grid paths, shortened paths, "
    "trajectories, conflicts.",
    "view_3d": "3D view of the obstacles and the trajectories.",
    "space_time": "Space-time diagram: normalised progress of every drone; spans inside conflict boxes "
    "shaded.",
    "distances": "Least pairwise distance and least obstacle clearance against time, with the required "
    "values.",
    "profiles": "Speed and acceleration of every drone, with the limits.",
    "speed_profile": "Speed along its flight path of the drone that loses most against its own "
    "time-optimal flight: as flown, its time-optimal profile alone, the corner speeds and the limits.",
    "strategies": "Strategy comparison: makespan and total flight time (separation violations on the bars).",
    "estimation_error": "Position estimation error of one drone (first run) with the EKF's 3-sigma band.",
    "nees": "NEES averaged over the Monte Carlo runs, with its 95% chi-square bounds.",
    "rigid_body": "Thrust over its maximum and body rate of one drone (first run, rigid-body plant) against "
    "the plan's.",
    "tracking_error": "Tracking error over time: mean over runs per drone and the 5-95% band.",
    "margins": "The buffers' trade-off. Left: the share of the closed-loop runs (all rounds) whose "
    "deficit against the planning distance exceeds a buffer, measured and fitted (Gumbel), with the "
    "buffers chosen (dotted). Right: each round's violation probability with its 95% interval, and "
    "the makespan of its plan; past the rounds, the accepted plan's validation runs (draws no round "
    "flew), where they were flown, up to their one-sided 95% bound.",
    "solve_times": "Distribution of the MPC solve times against the 50 ms budget.",
    "spread": "Flown paths of every Monte Carlo run around the reference, zoomed where a run came "
    "closest to an obstacle.",
    "coordination": "Coordination diagram of a pair: conflict boxes and the joint progress of the schedule.",
    "sensitivity": "Sensitivity: makespan of the schedule and its lower bound as one parameter moves.",
}
CAPTIONS_ZH = {
    "study_plans": "研究中各优化目标下经过验证的方案：每架无人机的飞行路径。",
    "study_sweep": "{label}：{p} 变化时的答案（先到与后到时刻、让行无人机的等待时间；虚线为答案改变处）。",
    "top_view": "俯视图：障碍物及其安全距离区、栅格路径、简化路径、轨迹与冲突点。",
    "view_3d": "障碍物与轨迹的三维视图。",
    "space_time": "时空图：各无人机的归一化进度，冲突区域内的时段以阴影标出。",
    "distances": "最小机间距离与最小障碍距离随时间的变化及其要求值。",
    "profiles": "各无人机的速度与加速度及其限值。",
    "speed_profile": "相对自身时间最优飞行损失最多的无人机沿飞行路径的速度："
    "实际飞行、单独飞行的时间最优剖面、转弯限速与限值。",
    "strategies": "策略比较：完工时间与总飞行时间（柱上为间隔违规次数）。",
    "estimation_error": "一架无人机（第一次运行）的位置估计误差及 EKF 的 3σ 区间。",
    "nees": "蒙特卡洛运行平均的 NEES 及其 95% 卡方置信界。",
    "rigid_body": "一架无人机（第一次运行，刚体模型）的推力/推力上限与机体角速度，及方案的对应值。",
    "tracking_error": "跟踪误差随时间的变化：各无人机的运行平均与 5-95% 区间。",
    "margins": "缓冲的权衡。左：闭环运行（各轮）中相对规划距离的亏缺超过某一缓冲的比例，实测与 Gumbel "
    "拟合，点线为所选缓冲。右：各轮的违例概率及其 95% 置信区间，以及该轮方案的完工时间；"
    "其后为采纳方案的验证仿真（各轮均未使用的抽样，若已进行），误差线至其 95% 单侧上界。",
    "solve_times": "MPC 求解时间分布与 50 毫秒预算。",
    "spread": "全部蒙特卡洛运行的实际飞行路径与参考轨迹，并放大最接近障碍物之处。",
    "coordination": "一对无人机的协调图：冲突区域与调度下的联合进度。",
    "sensitivity": "灵敏度：单个参数变化时调度的完工时间及其下界。",
}


def make_figures(
    scenario: Scenario,
    paths: PathSet,
    conflicts: ConflictSet,
    sched: ScheduleResult,
    traj: TrajectorySet,
    fid: FidelityResult,
    cfg: FiguresConfig,
    sens: SensitivityResult | None = None,
    study: StudyResult | None = None,
    safety: SafetyResult | None = None,
) -> FigureSet:
    """Every figure of the plan and of the closed loop, as matplotlib figures.

    The coordination and space-time diagrams show the timetable the trajectories fly: the
    trajectory stage's (its buffer may have been raised), at its common time stretch and with the
    smooth flights' common delay.
    """
    tt = traj.schedule.timetable
    paths = paths.chosen(traj.schedule.routes)
    conflicts = conflicts.select(conflicts.on_routes(traj.schedule.routes))
    flown = replace(tt, t=tuple(t * traj.stretch + traj.delay for t in tt.t))  # as timetable.csv
    sched = replace(traj.schedule, timetable=flown, comparison=sched.comparison)
    labels = Labels(cfg.lang)
    caps = CAPTIONS_ZH if labels.lang == "zh" else CAPTIONS_EN
    figs: dict[str, Figure] = {}
    captions: dict[str, str] = {}
    ids = scenario.drone_ids
    drone = ids.index(cfg.estimation_drone) if cfg.estimation_drone in ids else 0
    if cfg.estimation_drone and cfg.estimation_drone not in ids:
        raise ConfigError(
            f"figures.estimation_drone {cfg.estimation_drone!r} is not a drone of the scenario "
            f"({', '.join(ids)})"
        )
    with paper_style(labels):
        items = [
            ("top_view", lambda: plots.top_view(scenario, paths, conflicts, traj, labels)),
            ("view_3d", lambda: plots.view_3d(scenario, traj, labels) if scenario.dimension == 3 else None),
            ("space_time", lambda: plots.space_time(scenario, conflicts, sched, labels)),
            ("distances", lambda: plots.distances(scenario, traj, labels)),
            ("profiles", lambda: plots.profiles(scenario, traj, labels)),
            ("speed_profile", lambda: plots.speed_along_path(scenario, paths, sched, traj, labels)),
            ("strategies", lambda: plots.strategies(sched, labels)),
            ("estimation_error", lambda: closed_loop.estimation_error(scenario, fid, drone, labels)),
            ("rigid_body", lambda: closed_loop.rigid_body(scenario, fid, drone, labels)),
            ("nees", lambda: closed_loop.nees(scenario, fid, labels)),
            ("tracking_error", lambda: closed_loop.tracking_error(scenario, fid, labels)),
            ("solve_times", lambda: closed_loop.solve_times(fid, labels)),
            ("spread", lambda: closed_loop.spread(scenario, fid, labels)),
            ("margins", lambda: closed_loop.margins(safety, labels)),
            ("sensitivity", lambda: plots.sensitivity(sens, labels) if sens is not None else None),
        ]
        for name, make in items:
            fig = make()
            if fig is not None:
                figs[name] = fig
                captions[name] = caps[name]
        if study is not None and not study.empty:
            fig = study_plots.plans(scenario, study, labels)
            if fig is not None:
                figs["study_plans"] = fig
                captions["study_plans"] = caps["study_plans"]
            for label in dict.fromkeys(study.sweeps["sweep"]) if len(study.sweeps) else ():
                fig = study_plots.sweep(study, label, labels)
                if fig is not None:
                    name = sweep_name(label)
                    figs[name] = fig
                    captions[name] = caps["study_sweep"].format(label=label, p=study.labels.get(label, ""))
        for i, j in plots.worst_pairs(conflicts, cfg.coordination_pairs):
            name = f"coordination_{ids[i]}_{ids[j]}"
            figs[name] = plots.coordination(scenario, conflicts, sched, (i, j), labels)
            stop = "。" if labels.lang == "zh" else "."
            captions[name] = caps["coordination"].rstrip("。.") + f" ({ids[i]}, {ids[j]}){stop}"
    return FigureSet(tuple(figs), captions, labels.lang, figs, tuple(cfg.formats.split(",")), cfg.dpi)


__all__ = [
    "FigureSet",
    "FiguresConfig",
    "make_figures",
]
