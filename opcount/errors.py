"""Domain errors: everything the core raises on purpose derives from `OpcountError`.

The CLI turns these into one line on stderr and exit status 2.
"""

__all__ = ["OpcountError", "InvalidInputError"]


class OpcountError(Exception):
    """Base class of opcount's own errors."""


class InvalidInputError(OpcountError, ValueError):
    """A value given by the user (DOF, parameter, file) is not acceptable."""
