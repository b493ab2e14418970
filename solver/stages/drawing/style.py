"""One style for every figure: palette, sizes, fonts and the labels in English or Chinese.

* **Palette**: Okabe and Ito's eight colour-blind-safe colours, then Paul Tol's muted set; drone
  ``k`` keeps colour ``k`` in every figure and animation.
* **Sizes**: a single column is 3.5 in wide, a double column 7.2 in (the usual two-column paper);
  fonts 8 pt.
* **Chinese**: with ``lang="zh"`` the labels come from :data:`ZH` and the font is the first CJK
  font matplotlib finds (Noto Sans CJK, Source Han Sans, WenQuanYi, SimHei, ...); with none, a
  warning and English labels.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib import font_manager  # noqa: E402

PALETTE = (
    "#0072B2",
    "#E69F00",
    "#009E73",
    "#CC79A7",
    "#56B4E9",
    "#D55E00",
    "#F0E442",
    "#000000",
    "#332288",
    "#88CCEE",
    "#44AA99",
    "#117733",
    "#999933",
    "#DDCC77",
    "#CC6677",
    "#882255",
    "#AA4499",
    "#DDDDDD",
)
SINGLE = 3.5
"""Single-column width [in]."""
DOUBLE = 7.2
"""Double-column width [in]."""
OBSTACLE = "#7F7F7F"
CLEARANCE = "#BFBFBF"
LIMIT = "#D55E00"
SIGHT = "#CC79A7"
"""Where two coupled drones would see each other (line-of-sight regions)."""

CJK_FONTS = (
    "Noto Sans CJK SC",
    "Noto Sans CJK JP",
    "Noto Sans SC",
    "Source Han Sans SC",
    "Source Han Sans CN",
    "WenQuanYi Zen Hei",
    "WenQuanYi Micro Hei",
    "SimHei",
    "Microsoft YaHei",
    "PingFang SC",
    "Heiti SC",
    "AR PL UMing CN",
    "Droid Sans Fallback",
)

ZH = {
    "x [m]": "x [米]",
    "y [m]": "y [米]",
    "z [m]": "z [米]",
    "time [s]": "时间 [秒]",
    "obstacle": "障碍物",
    "clearance zone": "安全距离区",
    "grid path": "栅格路径",
    "shortened path": "简化路径",
    "trajectory": "轨迹",
    "start": "起点",
    "goal": "终点",
    "conflict": "冲突点",
    "Top view": "俯视图",
    "3D view": "三维视图",
    "arc length of {i} [m]": "{i} 的弧长 [米]",
    "conflict box": "冲突区域",
    "line of sight open": "视线未被遮挡",
    "first arrival": "先到者到达时刻",
    "last arrival": "后到者到达时刻",
    "answer changes": "答案改变处",
    "arrival [s]": "到达时刻 [s]",
    "hold of the drone giving way [s]": "让行无人机的等待时间 [s]",
    "{label}: the answer as {p} varies": "{label}：{p} 变化时的答案",
    "nobody waits": "无需等待",
    "{d} holds {s:.0f} s": "{d} 等待 {s:.0f} s",
    "{d} gives way": "{d} 让行",
    "{label} ({name}): who gives way, and the hold [s]": "{label}（{name}）：谁让行，等待多久 [s]",
    "schedule": "调度",
    "Coordination diagram {i} - {j}": "协调图 {i} - {j}",
    "progress s / L": "进度 s / L",
    "occupies a conflict box": "占用冲突区域",
    "Space-time diagram": "时空图",
    "least pairwise distance [m]": "最小机间距离 [米]",
    "least obstacle clearance [m]": "最小障碍距离 [米]",
    "separation": "安全间隔",
    "required clearance": "要求的安全距离",
    "speed [m/s]": "速度 [米/秒]",
    "acceleration [m/s²]": "加速度 [米/秒²]",
    "limit": "限值",
    "arc length along its path [m]": "沿路径的弧长 [米]",
    "flown": "实际飞行",
    "time-optimal alone": "单独飞行的时间最优剖面",
    "corner speed": "转弯限速",
    "planned limit": "计划限速",
    "Drone {d}: speed along its path": "无人机 {d}：沿路径的速度",
    "position error [m]": "位置误差 [米]",
    "±3σ (EKF)": "±3σ (EKF)",
    "error": "误差",
    "NEES (average of {k} runs)": "NEES ({k} 次运行平均)",
    "95% bounds": "95% 置信界",
    "tracking error [m]": "跟踪误差 [米]",
    "mean over runs": "运行平均",
    "5-95% over runs": "运行 5-95% 区间",
    "MPC solve time [ms]": "MPC 求解时间 [毫秒]",
    "solves": "求解次数",
    "50 ms budget": "50 毫秒预算",
    "flown (all runs)": "实际飞行 (全部运行)",
    "reference": "参考轨迹",
    "Monte Carlo spread": "蒙特卡洛散布",
    "makespan [s]": "完工时间 [秒]",
    "measured, clearance": "实测，避障",
    "measured, separation": "实测，间距",
    "Gumbel fit, clearance": "Gumbel 拟合，避障",
    "Gumbel fit, separation": "Gumbel 拟合，间距",
    "target": "目标",
    "buffer [m]": "缓冲 [米]",
    "share of runs beyond it": "超过该缓冲的运行比例",
    "violation probability": "违例概率",
    "round": "轮次",
    "validation": "验证",
    "total flight time [s]": "总飞行时间 [秒]",
    "separation violations": "间隔违规次数",
    "strategy": "策略",
    "none": "无协调",
    "prioritized": "优先级",
    "milp": "混合整数规划",
    "Estimation error of {d}": "{d} 的估计误差",
    "Thrust and body rate of {d}": "{d} 的推力与机体角速度",
    "thrust / maximum": "推力/上限",
    "body rate [rad/s]": "机体角速度 [rad/s]",
    "plan": "方案",
    "Strategy comparison": "策略比较",
    "t = {t:.1f} s": "t = {t:.1f} 秒",
    "zoom": "放大",
    "makespan": "完工时间",
    "lower bound": "下界",
    "no solution": "无解",
    "Sensitivity of the schedule": "调度的灵敏度",
}


def find_cjk_font() -> str | None:
    """Name of an installed font that covers Chinese, or None."""
    names = {f.name for f in font_manager.fontManager.ttflist}
    for name in CJK_FONTS:
        if name in names:
            return name
    return None


class Labels:
    """Label text in one language; ``L("time [s]")`` or ``L("arc length of {i} [m]", i="A")``."""

    def __init__(self, lang: str) -> None:
        self.font: str | None = None
        self.lang = "en"
        if lang == "zh":
            font = find_cjk_font()
            if font is None:
                warnings.warn(
                    "figures.lang=zh: no font with Chinese glyphs was found (install for example "
                    "fonts-noto-cjk); the figures are labelled in English",
                    stacklevel=2,
                )
            else:
                self.font = font
                self.lang = "zh"

    def __call__(self, text: str, **kw) -> str:
        if self.lang == "zh":
            text = ZH.get(text, text)
        return text.format(**kw) if kw else text


def color(k: int) -> str:
    """Colour of drone ``k`` (cycles after 18)."""
    return PALETTE[k % len(PALETTE)]


@contextmanager
def paper_style(labels: Labels):
    """rcParams of every figure (fonts, sizes, a deterministic PDF)."""
    rc = {
        "font.size": 8,
        "axes.titlesize": 9,
        "axes.labelsize": 8,
        "legend.fontsize": 7,
        "xtick.labelsize": 7,
        "ytick.labelsize": 7,
        "axes.grid": True,
        "grid.alpha": 0.25,
        "grid.linewidth": 0.5,
        "lines.linewidth": 1.2,
        "savefig.bbox": "tight",
        "savefig.pad_inches": 0.03,
        "pdf.fonttype": 42,
        "svg.hashsalt": "solver",
        "axes.unicode_minus": labels.lang != "zh",
    }
    if labels.font:
        rc["font.family"] = "sans-serif"
        rc["font.sans-serif"] = [labels.font, "DejaVu Sans"]
    with plt.rc_context(rc):
        yield
