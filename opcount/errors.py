"""Domain errors: everything the core raises on purpose derives from `OpcountError`.

The CLI turns these into one line on stderr and exit status 2.
"""

__all__ = ["OpcountError", "InvalidInputError", "shown"]


class OpcountError(Exception):
    """Base class of opcount's own errors."""


class InvalidInputError(OpcountError, ValueError, TypeError):
    """A value given by the user (DOF, parameter, file, an argument of the Python API) is not acceptable.

    It is a `ValueError` and a `TypeError`, so ``except ValueError`` and ``except TypeError`` both
    catch it, as Python users expect of a bad value (NaN gravity) and of a bad type (``mul_cost="4"``,
    None where a name belongs) alike; its message names the argument.
    """


def shown(value, limit: int = 40) -> str:
    """`repr(value)` cut to `limit` characters: an error line stays one readable line."""
    text = value if isinstance(value, str) else repr(value)
    text = repr(text) if isinstance(value, str) else text
    return text if len(text) <= limit else f"{text[:limit - 12]}...({len(text)} chars)"
