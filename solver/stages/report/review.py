"""The review page of a run: ``outputs/<name>/index.html``, the whole result on one page.

The page holds the headline numbers (each linked to the table it comes from), an interactive
view of the flown trajectories with a time slider (plotly: the drones' paths, the obstacles and
their clearance, every drone's position at the chosen time), the animation, every figure with its
caption, every table, and links to the paper (``report.pdf``, ``report.md``, ``report.tex``) and
to the run's command and settings. It uses relative links only -- the figures, the video and the
paper stay in their stage folders, and plotly's script is copied beside the paper -- so the run's
folder can be zipped and opened anywhere, offline. Its words follow the report's language.
"""

from __future__ import annotations

import html
import json
import math
from pathlib import Path
from typing import Any

import numpy as np

from ...scenario import Scenario
from ..tables import Table, TableSet
from ..trajectory import TrajectorySet

PLOTLY_JS = "plotly.min.js"
"""plotly's bundled script, copied into the report folder (the page loads ``report/plotly.min.js``)."""

HEADLINE = (
    ("results", "makespan_trajectory"),
    ("results", "bound"),
    ("results", "ratio"),
    ("results", "min_separation"),
    ("results", "min_clearance"),
    ("fidelity", "tracking_rmse"),
    ("fidelity", "violation_probability"),
    ("fidelity", "violation_interval"),
    ("solver", "milp_time"),
    ("solver", "mpc_median"),
)
"""(table, row key) of the numbers at the top of the page, where the tables have them."""

WORDS = {
    "en": {
        "headline": "Headline numbers", "view": "The flown plan",
        "view_note": "Drag to turn, scroll to zoom; the slider sets the time. Obstacles are drawn solid, "
        "their clearance as a transparent shell.", "animation": "Animation", "figures": "Figures",
        "tables": "Tables",
        "paper": "The paper", "run": "The run", "command": "Command", "settings": "Resolved settings",
        "time": "t", "no_pdf": "(not built: TeX was missing)", "view_loading": "Drawing the 3D view ...",
        "exports": "Flight-stack files",
    },
    "zh": {
        "headline": "主要结果", "view": "实际飞行方案", "view_note":
        "拖动旋转，滚轮缩放；滑块选择时刻。障碍物为实体，其避障距离为半透明外壳。", "animation": "动画",
        "figures": "图", "tables": "表", "paper": "论文", "run": "本次运行", "command": "命令",
        "settings": "各阶段设置", "time": "t", "no_pdf": "（未生成：缺少 TeX）",
        "view_loading": "正在绘制三维视图……", "exports": "飞控文件",
    },
}


def headline(tables: TableSet) -> list[dict[str, str]]:
    """The headline numbers: label, value, unit and the table they link to."""
    out = []
    by_name = {t.name: t for t in tables.tables}
    for name, key in HEADLINE:
        t = by_name.get(name)
        if t is None or key not in t.keys:
            continue
        row = t.rows[t.keys.index(key)]
        out.append({"label": row[0], "value": row[1], "unit": row[2] if len(row) > 2 else "", "table": name})
    return out


def table_html(t: Table) -> str:
    """A table as HTML (its cells as formatted; right-aligned where the table says so)."""
    align = ["right" if a == "r" else "left" for a in t.align]
    head = "".join(f'<th style="text-align:{a}">{html.escape(h)}</th>' for h, a in zip(t.header, align))
    def cell(c: str, a: str) -> str:
        return f'<td style="text-align:{a}">{html.escape(c)}</td>'

    body = "".join("<tr>" + "".join(cell(c, a) for c, a in zip(row, align)) + "</tr>" for row in t.rows)
    return f'<table id="table-{html.escape(t.name)}"><caption>{html.escape(t.title)}</caption>' \
           f"<thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def _obstacle_traces(scenario: Scenario) -> list[dict[str, Any]]:
    """Mesh traces of every obstacle (solid) and its clearance shell (transparent)."""
    traces = []
    c = scenario.obstacle_clearance
    zlo, zhi = float(scenario.bounds_min[2]), float(scenario.bounds_max[2])
    for o in scenario.obstacles:
        for grow, opacity, color in ((0.0, 0.9, "#8c8c8c"), (c, 0.15, "#d62728")):
            if grow == 0.0 or c > 0:
                x, y, z, i, j, k = _mesh(o, grow, zlo, zhi)
                traces.append({"type": "mesh3d", "x": x, "y": y, "z": z, "i": i, "j": j, "k": k,
                               "opacity": opacity, "color": color, "hoverinfo": "skip", "showlegend": False,
                               "flatshading": True})
    return traces


def _mesh(o, grow: float, zlo: float, zhi: float):
    """Vertices and triangles of a box, a cylinder (32 sides) or a sphere grown by ``grow`` [m]
    (unbounded heights cut at the world's)."""
    if o.kind == "box":
        lo = np.maximum(np.array(o.lo, float) - grow, [-np.inf, -np.inf, zlo])
        hi = np.minimum(np.array(o.hi, float) + grow, [np.inf, np.inf, zhi])
        x = [lo[0], hi[0], hi[0], lo[0], lo[0], hi[0], hi[0], lo[0]]
        y = [lo[1], lo[1], hi[1], hi[1], lo[1], lo[1], hi[1], hi[1]]
        z = [lo[2]] * 4 + [hi[2]] * 4
        faces = [(0, 1, 2), (0, 2, 3), (4, 5, 6), (4, 6, 7), (0, 1, 5), (0, 5, 4), (1, 2, 6), (1, 6, 5),
                 (2, 3, 7), (2, 7, 6), (3, 0, 4), (3, 4, 7)]
    elif o.kind == "cylinder":
        n = 32
        a = np.linspace(0, 2 * math.pi, n, endpoint=False)
        r = o.radius + grow
        z0 = max(zlo, o.z_min - grow) if math.isfinite(o.z_min) else zlo
        z1 = min(zhi, o.z_max + grow) if math.isfinite(o.z_max) else zhi
        cx, cy = o.center
        x = list(cx + r * np.cos(a)) * 2 + [cx, cx]
        y = list(cy + r * np.sin(a)) * 2 + [cy, cy]
        z = [z0] * n + [z1] * n + [z0, z1]
        faces = []
        for q in range(n):
            p = (q + 1) % n
            faces += [(q, p, n + p), (q, n + p, n + q), (2 * n, p, q), (2 * n + 1, n + q, n + p)]
    else:  # sphere
        m, n = 12, 24
        th = np.linspace(0, math.pi, m)
        ph = np.linspace(0, 2 * math.pi, n, endpoint=False)
        r = o.radius + grow
        cx, cy, cz = o.center
        x, y, z = [], [], []
        for t in th:
            for p in ph:
                x.append(cx + r * math.sin(t) * math.cos(p))
                y.append(cy + r * math.sin(t) * math.sin(p))
                z.append(cz + r * math.cos(t))
        faces = []
        for a_ in range(m - 1):
            for b in range(n):
                q, p = a_ * n + b, a_ * n + (b + 1) % n
                faces += [(q, p, p + n), (q, p + n, q + n)]
    i, j, k = (list(v) for v in zip(*faces))
    return [float(v) for v in x], [float(v) for v in y], [float(v) for v in z], i, j, k


def view_figure(
    scenario: Scenario, traj: TrajectorySet, step: float = 1.0, lang: str = "en"
) -> dict[str, Any]:
    """A plotly figure (as plain data) of the flown plan: each drone's path, the obstacles with
    their clearance, and frames every ``step`` seconds of every drone's position, with a slider."""
    t0 = min(float(d.breaks[0]) for d in traj.drones)
    t1 = max(float(d.breaks[-1]) for d in traj.drones)
    times = np.arange(t0, t1 + 1e-9, step)
    if times[-1] < t1:
        times = np.append(times, t1)
    paths = []
    for d in traj.drones:
        ts = np.linspace(float(d.breaks[0]), float(d.breaks[-1]), 300)
        p = d.evaluate(ts)
        paths.append({"type": "scatter3d", "mode": "lines", "x": p[:, 0].round(2).tolist(),
                      "y": p[:, 1].round(2).tolist(), "z": p[:, 2].round(2).tolist(), "name": d.drone,
                      "line": {"width": 3}, "hoverinfo": "name"})

    def positions(t: float) -> dict[str, Any]:
        pts = np.array([d.evaluate(np.clip([t], d.breaks[0], d.breaks[-1]))[0] for d in traj.drones])
        return {"type": "scatter3d", "mode": "markers+text", "x": pts[:, 0].round(2).tolist(),
                "y": pts[:, 1].round(2).tolist(), "z": pts[:, 2].round(2).tolist(),
                "text": [d.drone for d in traj.drones], "marker": {"size": 5, "color": "#111"},
                "textposition": "top center", "showlegend": False, "hoverinfo": "text"}

    static = paths + _obstacle_traces(scenario)
    moving = len(static)
    frames = [{"name": f"{t:.1f}", "data": [positions(float(t))], "traces": [moving]} for t in times]
    word = WORDS.get(lang, WORDS["en"])["time"]
    every = max(1, len(times) // 15)  # about fifteen labelled ticks
    lo, hi = scenario.bounds_min, scenario.bounds_max
    span = np.maximum(hi - lo, 1e-9)
    z_range = [float(lo[2]), float(hi[2])] if hi[2] > lo[2] else [-1.0, 1.0]  # a 2D world is flat
    layout = {
        "margin": {"l": 0, "r": 0, "t": 0, "b": 0},
        "scene": {
            "xaxis": {"range": [float(lo[0]), float(hi[0])], "title": "x [m]"},
            "yaxis": {"range": [float(lo[1]), float(hi[1])], "title": "y [m]"},
            "zaxis": {"range": z_range, "title": "z [m]"},
            "aspectmode": "manual",
            "aspectratio": {
                "x": 1.0, "y": float(span[1] / span[0]), "z": float(max(span[2] / span[0], 0.05)),
            },
        },
        "sliders": [{
            "active": 0, "currentvalue": {"prefix": f"{word} = ", "suffix": " s"}, "x": 0.12, "len": 0.88,
            "steps": [{"label": f"{t:.0f}" if k % every == 0 else "", "method": "animate",
                       "args": [[f"{t:.1f}"], {"mode": "immediate", "frame": {"duration": 0, "redraw": True},
                                               "transition": {"duration": 0}}]} for k, t in enumerate(times)],
        }],
        "updatemenus": [{"type": "buttons", "showactive": False, "x": 0.0, "y": 0.0, "xanchor": "left",
                         "yanchor": "top", "direction": "right", "buttons": [
            {"label": "▶", "method": "animate",
             "args": [None, {"frame": {"duration": 100, "redraw": True}, "fromcurrent": True}]},
            {"label": "❚❚", "method": "animate", "args": [[None], {"mode": "immediate"}]},
        ]}],
        "legend": {"x": 0.0, "y": 1.0},
    }
    return {"data": [*static, positions(float(times[0]))], "layout": layout, "frames": frames}


def review_page(
    env,
    scenario: Scenario,
    tables: TableSet,
    figures: list[tuple[str, str]],
    video: bool,
    traj: TrajectorySet,
    lang: str,
    command: str,
    settings_yaml: str,
    exports: tuple = (),
) -> str:
    """The page's HTML, from ``partials/review.html.j2`` of the report templates, with the link
    to ``report.pdf`` (:func:`without_pdf` takes it out when the PDF is not built)."""
    words = WORDS.get(lang, WORDS["en"])
    view = view_figure(scenario, traj, lang=lang)
    return env.get_template("partials/review.html.j2").render(
        lang=lang,
        title=scenario.report_title or scenario.name,
        description=scenario.description or "",
        w=words,
        headline=headline(tables),
        tables=[table_html(t) for t in tables.tables],
        figures=figures,
        video=video,
        view_json=json.dumps(view, separators=(",", ":")),
        command=command,
        settings=settings_yaml,
        pdf_link=PDF_LINK,
        plotly=f"report/{PLOTLY_JS}",
        exports=[(e.format, f"{e.folder}/index.csv", e.summary) for e in exports],
    )


PDF_LINK = '<a href="report/report.pdf">report.pdf</a> · '
DOCX_LINK = '<a href="report/report.docx">report.docx</a> · '


def without_pdf(page: str, lang: str) -> str:
    """The page without its link to ``report.pdf``, which says why instead."""
    note = WORDS.get(lang, WORDS["en"])["no_pdf"]
    return page.replace(PDF_LINK, f"report.pdf {note} · ", 1)


def plotly_script() -> Path:
    """plotly's bundled ``plotly.min.js`` (shipped in the plotly package)."""
    import plotly

    return Path(plotly.__file__).parent / "package_data" / PLOTLY_JS


__all__ = ["HEADLINE", "PLOTLY_JS", "headline", "plotly_script", "review_page", "table_html", "view_figure",
           "without_pdf"]
