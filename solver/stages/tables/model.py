"""The tables stage's results: one :class:`Table` of formatted cells, the :class:`TableSet` (its
settings are in :mod:`.config`)."""

from __future__ import annotations

from dataclasses import dataclass, field

import pandas as pd

DASH = "-"
"""The cell of a missing or undefined value."""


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
    ``time_limit``, ...), ``schedule_searched`` (``no`` when the prioritized start spent the
    budget and the MILP was not searched), ``strategy``, ``objective``, ``nees_consistent``
    (``yes`` when the mean NEES lies inside its 95% band)."""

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


