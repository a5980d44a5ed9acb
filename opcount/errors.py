"""Domain errors: everything the core raises on purpose derives from `OpcountError`.

The CLI turns these into one line on stderr and exit status 2.
"""

__all__ = ["OpcountError", "InvalidInputError", "shown"]


class OpcountError(Exception):
    """Base class of opcount's own errors."""


class InvalidInputError(OpcountError, ValueError):
    """A value given by the user (DOF, parameter, file) is not acceptable."""


def shown(value, limit: int = 40) -> str:
    """`repr(value)` cut to `limit` characters: an error line stays one readable line."""
    text = value if isinstance(value, str) else repr(value)
    text = repr(text) if isinstance(value, str) else text
    return text if len(text) <= limit else f"{text[:limit - 12]}...({len(text)} chars)"
