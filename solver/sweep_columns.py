"""The columns of a sweep's ``results.csv`` after its parameters: what ``solver sweep`` writes and
what the pipeline reads back for the report."""

METRICS = (
    "status",
    "makespan_s",
    "first_arrival_s",
    "total_time_s",
    "bound_s",
    "own_path_s",
    "delay_s",
    "boxes",
    "milp_gap",
    "min_separation_m",
    "min_clearance_m",
    "trajectory_makespan_s",
    "tracking_rmse_m",
    "violation_probability",
    "message",
)
"""Result columns after the parameters (deterministic)."""
TIMING = ("milp_time_s", "wall_time_s")
"""Result columns that are wall times (they differ from run to run)."""
