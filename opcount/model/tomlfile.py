"""Reading the small TOML files a model comes from (planar parameters, DH tables), with every
failure as one line: missing, not a regular file, too large, nested too deeply, not TOML."""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

from ..errors import InvalidInputError
from .limits import file_named

__all__ = ["MAX_TOML_BYTES", "MAX_NESTING", "read_toml"]

#: A model file larger than this is refused unread (a FIFO would block, /dev/zero never end).
MAX_TOML_BYTES = 1 << 20
#: Deeper arrays or inline tables are refused before parsing: tomllib recurses per level, so
#: whether it fails depends on the interpreter's recursion limit; a model needs two levels.
MAX_NESTING = 16


def _nesting(text: str) -> int:
    """The deepest nesting of [ ] and { } in `text` outside strings and comments."""
    depth = deepest = 0
    quote = None
    i = 0
    while i < len(text):
        ch = text[i]
        if quote:
            if ch == "\\" and quote == '"':
                i += 1
            elif ch == quote:
                quote = None
        elif ch in "\"'":
            quote = ch
        elif ch == "#":
            while i < len(text) and text[i] != "\n":
                i += 1
        elif ch in "[{":
            depth += 1
            deepest = max(deepest, depth)
        elif ch in "]}":
            depth -= 1
        i += 1
    return deepest


def read_toml(path: str | os.PathLike, what: str) -> dict:
    """The document in the TOML file `path`; `what` names the file in messages ("DH file")."""
    if not isinstance(path, (str, os.PathLike)) or not str(path).strip():
        raise InvalidInputError(f"{what}: no file name given ({path!r})")
    path = Path(path)
    file = file_named(what, path)
    try:
        if path.exists() and not path.is_dir() and not path.is_file():
            raise InvalidInputError(f"{file} is not a regular file")
        with path.open("rb") as stream:  # read no more than the limit, whatever stat said before
            raw = stream.read(MAX_TOML_BYTES + 1)
        if len(raw) > MAX_TOML_BYTES:
            raise InvalidInputError(f"{file} is larger than {MAX_TOML_BYTES} bytes")
        text = raw.decode("utf-8")
        if _nesting(text) > MAX_NESTING:
            raise InvalidInputError(f"{file}: arrays nested too deeply (more than {MAX_NESTING} levels)")
        return tomllib.loads(text)
    except FileNotFoundError:
        raise InvalidInputError(f"{file} not found") from None
    except IsADirectoryError:
        raise InvalidInputError(f"{file} is a directory") from None
    except RecursionError:
        raise InvalidInputError(f"{file}: arrays nested too deeply") from None
    except tomllib.TOMLDecodeError as exc:
        raise InvalidInputError(f"{file} is not valid TOML: {exc}") from None
    except UnicodeDecodeError:
        raise InvalidInputError(f"{file} is not valid TOML: not UTF-8 text") from None
    except OSError as exc:
        raise InvalidInputError(f"cannot read {file}: {exc.strerror}") from None
