"""Loading a scenario: the YAML file, its problem and the analyses it asks for."""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import yaml

from ..errors import ScenarioError
from .model import (
    MAX_FILE_BYTES,
    MAX_VALUES,
    Scenario,
)
from .problem import parse_problem
from .study_design import parse_study
from .variants import parse_sensitivity

# ----------------------------------------------------------------------------------------------
# Loading
# ----------------------------------------------------------------------------------------------


def load_scenario(path: str | Path) -> Scenario:
    """Read, parse and validate a scenario file.

    Raises
    ------
    ScenarioError
        For a missing or unreadable file, a YAML syntax error (with its line and column), or any
        invalid content (see :func:`parse_scenario`).
    """
    path = Path(path)
    try:
        size = path.stat().st_size if path.is_file() else 0
    except OSError:
        size = 0
    if size > MAX_FILE_BYTES:
        raise ScenarioError(
            f"{path}: {size:,} bytes is too large for a scenario file (at most {MAX_FILE_BYTES:,})"
        )
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ScenarioError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ScenarioError(f"{path}: is a directory, not a scenario file") from None
    except UnicodeDecodeError as exc:
        raise ScenarioError(f"{path}: not UTF-8 text ({exc.reason} at byte {exc.start})") from None
    except OSError as exc:
        raise ScenarioError(f"{path}: cannot be read ({exc.strerror})") from None
    return parse_scenario_text(text, source=str(path))


def parse_scenario_text(text: str, source: str = "<scenario>") -> Scenario:
    """Parse YAML text into a validated :class:`Scenario` (see :func:`parse_scenario`)."""
    try:
        data = yaml.load(text, Loader=_UniqueKeyLoader)  # noqa: S506 - a SafeLoader subclass
    except yaml.MarkedYAMLError as exc:
        mark = exc.problem_mark or exc.context_mark
        where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        problem = exc.problem or exc.context or "invalid YAML"
        raise ScenarioError(f"{source}: YAML syntax error at {where}{problem}") from None
    except yaml.reader.ReaderError as exc:
        char = exc.character if isinstance(exc.character, int) else ord(exc.character)
        raise ScenarioError(
            f"{source}: character #x{char:04x} at position {exc.position} is not allowed in YAML text"
        ) from None
    except yaml.YAMLError as exc:
        raise ScenarioError(f"{source}: YAML error: {' '.join(str(exc).split())}") from None
    except RecursionError:
        raise ScenarioError(f"{source}: YAML nesting too deep") from None
    if data is None:
        raise ScenarioError(f"{source}: the file is empty")
    size = _expanded_size(data, MAX_VALUES)
    if size < 0:
        raise ScenarioError(f"{source}: a YAML alias refers to a value that contains it (a cycle)")
    if size > MAX_VALUES:
        raise ScenarioError(
            f"{source}: its YAML aliases expand to more than {MAX_VALUES:,} values (aliases of "
            "aliases); write the values out"
        )
    try:
        return parse_scenario(data)
    except ScenarioError as exc:
        raise ScenarioError(f"{source}: {exc}") from None


def _expanded_size(data: Any, limit: int) -> int:
    """Number of values in ``data`` with every alias expanded (shared objects counted once per
    reference), any number above ``limit`` once that is exceeded, or -1 when a value contains
    itself (``&a [*a]``: an endless expansion).

    ``size(node) = 1 + sum(size(child))``, memoised by object identity, so the cost is that of
    the distinct objects, not of the expansion."""
    sizes: dict[int, int] = {}
    open_: set[int] = set()  # entered, not yet sized: met again below itself, a cycle
    stack: list[tuple[Any, bool]] = [(data, False)]
    while stack:
        node, ready = stack.pop()
        if not isinstance(node, (dict, list)) or id(node) in sizes:
            continue
        items = node.values() if isinstance(node, dict) else node
        children = [c for c in items if isinstance(c, (dict, list))]
        if not ready:
            if id(node) in open_:
                return -1
            open_.add(id(node))
            stack.append((node, True))
            for c in children:
                if id(c) in open_:
                    return -1
                if id(c) not in sizes:
                    stack.append((c, False))
            continue
        open_.discard(id(node))
        total = 1 + len(node) - len(children) + sum(sizes.get(id(c), 1) for c in children)
        sizes[id(node)] = min(total, limit + 1)
    return sizes.get(id(data), 1)


class _UniqueKeyLoader(yaml.SafeLoader):
    """SafeLoader that refuses duplicate keys in a mapping (YAML itself keeps the last one)."""


def _construct_mapping(loader: yaml.SafeLoader, node: yaml.MappingNode, deep: bool = False):
    loader.flatten_mapping(node)
    seen: dict[Any, Any] = {}
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        try:
            duplicate = key in seen
        except TypeError:
            raise yaml.constructor.ConstructorError(
                None, None, "a mapping key must be a plain value", key_node.start_mark
            ) from None
        if duplicate:
            raise yaml.constructor.ConstructorError(None, None, f"duplicate key {key!r}", key_node.start_mark)
        seen[key] = True
    return loader.construct_mapping(node, deep=deep)


_UniqueKeyLoader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)



def parse_scenario(data: Any) -> Scenario:
    """Validate a parsed YAML document and build a :class:`Scenario`: its problem
    (:func:`~.problem.parse_problem`, which says what is checked) and the analyses it asks for
    (``sensitivity``: :func:`~.variants.parse_sensitivity`; ``study``:
    :func:`~.study_design.parse_study`), each checked against the problem."""
    scenario = parse_problem(data)
    if data.get("sensitivity") is not None:
        scenario = dataclasses.replace(scenario, sensitivity=parse_sensitivity(data["sensitivity"], scenario))
    if data.get("study") is not None:
        scenario = dataclasses.replace(scenario, study=parse_study(data["study"], scenario))
    return scenario
