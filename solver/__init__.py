"""Multi-drone cooperative, obstacle-avoiding trajectory planning, from a scenario file to a
verified plan and a report."""

__version__ = "0.1.0"
