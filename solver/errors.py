"""The exception hierarchy of the toolkit.

Every error the toolkit raises on purpose is a :class:`SolverError`. The CLI maps each class to
one readable line and an exit status (:attr:`SolverError.exit_status`):

* 2 -- the input is wrong (:class:`ScenarioError`, :class:`ConfigError`, :class:`ArtifactError`);
* 3 -- the input is valid but has no solution (:class:`NoPathError`, :class:`InfeasibleError`);
* 4 -- the run could not finish for a reason outside the problem: a solver failed or ran out of
  time without an answer, a worker process died, a file could not be written
  (:class:`RunFailure`); the problem may well have a solution.
"""

from __future__ import annotations


class SolverError(Exception):
    """Base class of every error raised on purpose by the toolkit."""

    exit_status: int = 1


class ScenarioError(SolverError, ValueError):
    """A scenario file is malformed or invalid; the message names the field and the value."""

    exit_status = 2


class ConfigError(SolverError, ValueError):
    """A stage setting (``--set section.key=value`` or a config mapping) is unknown or invalid."""

    exit_status = 2


class ArtifactError(SolverError, RuntimeError):
    """A stored artifact that a stage needs is missing or does not match its manifest."""

    exit_status = 2


class NoPathError(SolverError, RuntimeError):
    """A valid scenario in which some drone cannot reach its goal; the message names the drone."""

    exit_status = 3


class InfeasibleError(SolverError, RuntimeError):
    """A valid scenario whose constraints cannot all be met (for example deadlines).

    Parameters
    ----------
    message
        What cannot be met, naming drones and limits.
    status
        The solver's own status string, when a solver decided it.
    """

    exit_status = 3

    def __init__(self, message: str, status: str | None = None) -> None:
        super().__init__(message)
        self.status = status

    def __reduce__(self):  # keep the status across processes
        return (type(self), (str(self), self.status))


class RunFailure(SolverError, RuntimeError):
    """The run could not finish for a reason outside the problem, and says what to change.

    A solver that stops without an answer (a time limit reached before any solution, a
    numerical failure), a worker process killed by the system (for lack of memory), an output
    folder that cannot be written. Nothing is decided about the problem itself, so this is not
    status 3.
    """

    exit_status = 4


class SearchStopped(RunFailure):
    """A solver stopped at its time or node limit before it found any solution."""


class ReportError(SolverError, RuntimeError):
    """The report could not be built (a LaTeX error, with its first message)."""

    exit_status = 1
