"""What a run knows about itself: the command, the settings of every stage, the versions.

Two stages need more than the results before them: ``sensitivity`` re-runs earlier stages with
the run's own settings, and ``report`` writes the reproducibility appendix. The runner hands
them, as the pseudo-inputs ``configs`` and ``run``, the objects defined here, and hashes them
like results, so a change of command or settings re-renders the report.
"""

from __future__ import annotations

import dataclasses
import platform
import sys
from dataclasses import dataclass
from importlib import metadata
from pathlib import Path
from typing import Any

from . import __version__

PACKAGES = (
    "numpy",
    "scipy",
    "pandas",
    "PyYAML",
    "numba",
    "PuLP",
    "highspy",
    "cvxpy",
    "clarabel",
    "filterpy",
    "matplotlib",
    "Jinja2",
    "imageio-ffmpeg",
)
"""Distributions whose versions the report's appendix lists."""


def package_versions() -> dict[str, str]:
    """``{name: version}`` of the toolkit, Python and :data:`PACKAGES` (``-`` when missing)."""
    out = {"solver": __version__, "Python": sys.version.split()[0], "platform": platform.system()}
    for name in PACKAGES:
        try:
            out[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            out[name] = "-"
    return out


@dataclass(frozen=True)
class RunContext:
    """The run as the report's appendix describes it."""

    command: str
    """A command that reproduces the run (``python -m solver run ...``)."""
    scenario_file: str | None
    """The scenario file as given, or None."""
    scenario_sha256: str | None
    """SHA-256 of the file's bytes."""
    scenario_digest: str
    """SHA-256 of the canonical problem (equal for files that mean the same problem)."""
    configs: dict[str, dict[str, Any]]
    """Stage -> resolved settings (plain values)."""
    versions: dict[str, str]
    """See :func:`package_versions`."""
    out_dir: Path = dataclasses.field(compare=False)
    """Where the run writes (to find the figures to copy); not part of the hash."""

    def hashable(self) -> dict[str, Any]:
        """Everything but the output folder."""
        return {
            "command": self.command,
            "scenario_file": self.scenario_file,
            "scenario_sha256": self.scenario_sha256,
            "scenario_digest": self.scenario_digest,
            "configs": self.configs,
            "versions": self.versions,
        }
