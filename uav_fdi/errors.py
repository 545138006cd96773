"""Exceptions raised at the package boundary.

Every error a user can cause (bad scenario file, bad CLI option, bad aircraft
file, infeasible request) is a :class:`UserInputError` whose message names the
offending field and says how to fix it.  The CLI turns it into a one-line
message and exit code 2, without a traceback.

:class:`ArgumentError` is the other kind: a programming error of the calling
code (an array of the wrong shape handed to a library routine).  It is not
caught by the CLI, so its traceback shows where the bug is.
"""

__all__ = ["UserInputError", "TrimError", "DesignError", "ArgumentError"]


class UserInputError(ValueError):
    """Bad input from the user: names the field and the fix."""


class TrimError(UserInputError):
    """A trim request that cannot be met (e.g. below stall speed)."""


class DesignError(UserInputError):
    """A control or observer design request that cannot be met."""


class ArgumentError(ValueError):
    """A wrong argument from calling code (shape, dimension): a bug to fix, not user input."""
