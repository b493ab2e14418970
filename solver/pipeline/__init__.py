"""The pipeline: the stage registry (:mod:`.registry`), the runner that decides what is stale
and calls each stage (:mod:`.runner`), manifests (:mod:`.manifest`) and the stage cache sweeps
share (:mod:`.cache`).

The names below load the stages when first asked for (``from solver.pipeline import Runner``),
so that the command line reads the stage names of :mod:`.registry` without them.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # what the names are, for type checkers and editors
    from ..stages.base import Stage
    from .registry import lang_overrides, stage_configs
    from .runner import Runner, RunReport

    STAGES: tuple[Stage, ...]

__all__ = ["STAGES", "RunReport", "Runner", "lang_overrides", "stage_configs"]


def __getattr__(name: str) -> Any:
    if name == "STAGES":
        from .registry import load_stages

        return load_stages()
    if name in ("RunReport", "Runner"):
        from . import runner

        return getattr(runner, name)
    if name in ("lang_overrides", "stage_configs"):
        from . import registry

        return getattr(registry, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
