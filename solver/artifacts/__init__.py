"""Artifact files: how each stage's typed result is written to and read from its folder.

Floats are written with Python's shortest round-trip representation, so a result read back is
bit-for-bit the result written, and the same result always gives the same bytes.

Writes go to a temporary folder that replaces the stage's folder in two renames
(:class:`AtomicDir`); an interrupted run leaves the last good folder (or its backup, restored by
:func:`recover`) and never a half-written file.
"""

from __future__ import annotations

from .common import AtomicDir, read_csv, read_npz, recover, sha256_file, write_csv, write_json, write_npz
from .conflicts import CONFLICT_COLUMNS, read_conflicts, write_conflicts
from .fidelity import read_fidelity, write_fidelity
from .figures import read_animations, read_figures, read_study, write_animations, write_figures, write_study
from .paths import FLIGHT_COLUMNS, read_paths, write_paths
from .report import read_report, read_sensitivity, read_tables, write_report, write_sensitivity, write_tables
from .safety import read_safety, write_safety
from .scenario import read_scenario_stage, write_scenario
from .schedule import HOLD_COLUMNS, read_schedule, read_verification, write_schedule, write_verification
from .sweeps import read_sweep, write_sweep
from .trajectory import SAMPLE_COLUMNS, read_trajectory, trajectory_stats, write_trajectory

__all__ = [
    "AtomicDir",
    "CONFLICT_COLUMNS",
    "FLIGHT_COLUMNS",
    "HOLD_COLUMNS",
    "SAMPLE_COLUMNS",
    "read_animations",
    "read_conflicts",
    "read_csv",
    "read_fidelity",
    "read_figures",
    "read_npz",
    "read_paths",
    "read_report",
    "read_safety",
    "read_scenario_stage",
    "read_schedule",
    "read_sensitivity",
    "read_study",
    "read_sweep",
    "read_tables",
    "read_trajectory",
    "read_verification",
    "recover",
    "sha256_file",
    "trajectory_stats",
    "write_animations",
    "write_conflicts",
    "write_csv",
    "write_fidelity",
    "write_figures",
    "write_json",
    "write_npz",
    "write_paths",
    "write_report",
    "write_safety",
    "write_scenario",
    "write_schedule",
    "write_sensitivity",
    "write_study",
    "write_sweep",
    "write_tables",
    "write_trajectory",
    "write_verification",
]
