"""The tables of a study: its answers, key figures, thresholds and sweeps."""

from __future__ import annotations

from ...scenario import Scenario
from ...scenario.study_design import label_key, sweep_name
from ..schedule import SOLVED
from ..study import StudyResult
from .model import DASH, Table
from .summary import short_number
from .words import OBJECTIVE_WORDS, Words, kv_table, num


def _joined(names: list[str], w: Words) -> str:
    """``A``, ``A and B``, ``A, B and C`` (Chinese: ``A、B``)."""
    if w.lang == "zh" or len(names) < 2:
        return "、".join(names)
    return ", ".join(names[:-1]) + " and " + names[-1]


def answer_text(text: str, w: Words) -> str:
    """An answer of the study (``A gives way, A-B opposite sides``) in the table language."""
    if w.lang != "zh":
        return text
    for en, zh in (("none gives way", "无需让行"), (" gives way", " 让行"), ("opposite sides", "异侧绕行"),
                   ("same side", "同侧绕行"), ("no solution", "无解"), (", ", "，")):
        text = text.replace(en, zh)
    return text


def study_tables(s: Scenario, st: StudyResult, w: Words) -> list[Table]:
    """The study's answers (one row per objective and drone, plus their key figures), its
    thresholds, and one table per one-parameter sweep (the grid values)."""
    rows, items = [], []
    for r in st.answers.to_dict("records"):
        label = str(r["label"])
        objective = w(OBJECTIVE_WORDS.get(str(r["objective"]), str(r["objective"])))
        solved = r.get("status") in SOLVED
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
        kv_table("study_summary", "Key figures of the answers", w, items),
    ]
    out.append(_thresholds_table(st, w))
    return out + _sweep_tables(st, w)


def _thresholds_table(st: StudyResult, w: Words) -> Table:
    """Where the answer changes along each sweep."""
    th = st.thresholds
    return Table(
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
                f"{short_number(t['lo'])}-{short_number(t['hi'])}",
                answer_text(str(t["before"]), w),
                answer_text(str(t["after"]), w),
            )
            for t in th.to_dict("records")
        ),
        "llllll",
    )


def _sweep_tables(st: StudyResult, w: Words) -> list[Table]:
    """One table per one-parameter sweep: the grid values (a map's figure carries it)."""
    out: list[Table] = []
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
            cells = [short_number(v)]
            for o in objectives:
                r = part[(part["v1"] == v) & (part["objective"] == o)].to_dict("records")[0]
                ok = r.get("status") in SOLVED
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
