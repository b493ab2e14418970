"""The three formats of a table, from one :class:`Table`: CSV, LaTeX (booktabs) and Markdown; and a
sweep's rows as a table."""

from __future__ import annotations

import pandas as pd

from .model import Table
from .words import Words, count, num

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
    w = Words(lang)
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
