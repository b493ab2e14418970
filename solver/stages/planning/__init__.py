"""Planning a problem: the one chain of paths, conflicts, schedule and trajectories
(:mod:`.chain`, :func:`plan`) and the closed-loop margins, the loop that plans with it and flies
the plan until its buffers hold (:mod:`.margins`)."""

from .chain import UNTIL, Plan, plan

__all__ = ["UNTIL", "Plan", "plan"]
