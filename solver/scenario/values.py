"""Lists of values as a command line or a scenario writes them: ``5,10,20`` or ``start:stop:step``
(``solver sweep --param``, a study's sweeps)."""

from __future__ import annotations

import math
import re
from typing import Any

from ..errors import ConfigError


def parse_values(text: str, where: str) -> tuple[Any, ...]:
    """``5,10,20`` or ``start:stop:step`` (numbers), each item read as a YAML scalar.

    Raises
    ------
    ConfigError
        For an empty list, a range that is not three numbers with a step of the right sign, or
        more than 1000 values.
    """
    text = text.strip()
    if not text:
        raise ConfigError(f"{where}: no values")
    if text.count(":") == 2 and "," not in text:
        try:
            start, stop, step = (float(x) for x in text.split(":"))
        except ValueError:
            raise ConfigError(f"{where}: a range is start:stop:step, three numbers; got {text!r}") from None
        if step == 0 or (stop - start) * step < 0 or not all(map(math.isfinite, (start, stop, step))):
            raise ConfigError(f"{where}: the range {text!r} never reaches its stop")
        n = int(math.floor((stop - start) / step + 1e-9)) + 1
        if n > 1000:
            raise ConfigError(f"{where}: the range {text!r} has {n} values; at most 1000")
        values = [start + k * step for k in range(n)]
        if start.is_integer() and step.is_integer():  # whole numbers stay whole
            return tuple(int(round(v)) for v in values)
        return tuple(float(f"{v:.10g}") for v in values)  # 0.1 + 0.2 is written 0.3
    items = [t.strip() for t in text.split(",")]
    if any(not t for t in items):
        raise ConfigError(f"{where}: an empty value in {text!r}")
    if len(items) > 1000:
        raise ConfigError(f"{where}: {len(items)} values; at most 1000")
    return tuple(_value(t) for t in items)


def _value(text: str) -> Any:
    """A number (``10``, ``2.5``, ``1e1``), else the text itself (``on`` stays the word ``on``;
    a stage setting reads it again as its own type)."""
    if re.fullmatch(r"[-+]?\d+", text):
        return int(text)
    try:
        v = float(text)
    except ValueError:
        return text
    return v if math.isfinite(v) else text
