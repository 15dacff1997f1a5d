"""Exceptions raised by strongarm.

Every error a user can cause is a :class:`StrongarmError`, a subclass of the
built-in :class:`ValueError`, so ``except ValueError`` also catches them.  The
message names the offending field (a config path such as ``compensator.Kh`` or
a function argument) and the problem, in one line; the CLI prints it as is and
exits with status 2.
"""

from __future__ import annotations

__all__ = [
    "StrongarmError",
    "ConfigError",
    "ModelError",
    "InputError",
    "AnalysisError",
    "NotSupportedError",
    "NotApplicableError",
    "InternalError",
]


class StrongarmError(ValueError):
    """Base class of every error strongarm raises for bad input.

    Parameters
    ----------
    message : str
        What is wrong, in one line.
    field : str, optional
        The config path or argument name the problem is about.  When given,
        the text of the exception is ``"<field>: <message>"``.
    """

    def __init__(self, message: str, field: str | None = None):
        self.field = field
        self.message = message
        text = f"{field}: {message}" if field else message
        super().__init__(text)


class ConfigError(StrongarmError):
    """A config file or ``--set`` override is malformed or inconsistent."""


class ModelError(StrongarmError):
    """Parameters that are valid one by one but give an unusable model.

    Examples: an unstable primary loop, an improper transfer function where a
    proper one is required, an ill-posed interconnection.
    """


class InputError(StrongarmError):
    """A time signal, CSV file or input spec given to a simulation is bad."""


class AnalysisError(StrongarmError):
    """An analysis cannot be carried out on the given system or range."""


class NotSupportedError(StrongarmError):
    """The requested operation is not supported for this kind of system."""


class NotApplicableError(NotSupportedError, AttributeError):
    """The system has no such part: e.g. the blocks of a system given only by its
    characteristic quasi-polynomial, asked for by a simulation or a small-gain test.

    It is also an :class:`AttributeError`, so ``hasattr(system, "extender")`` stays a
    plain yes/no question while any other use is refused with a message (exit 2)
    instead of failing inside the analysis.
    """


class InternalError(RuntimeError):
    """Two results of one analysis contradict each other (e.g. a sufficient condition holds
    where the exact analysis finds an unstable root): a defect in strongarm, never the user's
    input, so it is not a :class:`StrongarmError`.  The CLI reports it in one line as an
    internal error (exit status 1); no verdict of that analysis is output.  (Where a parameter
    lies many decades outside any physical range, the numerics are the likely cause, and the
    analyses raise an :class:`AnalysisError` naming it instead:
    :func:`strongarm.analysis.consistency.check_verdicts`.)
    """
