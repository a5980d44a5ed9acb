"""What text from a model file may become in each output: names are data, never code.

A URDF, a DH table or a command line is untrusted input, and its names and paths reach C
sources, build files, Markdown, LaTeX, CSV and the terminal. Each output has one function
here, and every generator and exporter goes through it:

- `c_identifier`: a strict, injective mangling into ``[A-Za-z_][A-Za-z0-9_]*`` (keywords and a
  leading digit handled);
- `c_comment`: text inside ``/* ... */`` that can never close it, never a newline, ASCII only;
- `c_string`: the body of a C string literal;
- `build_comment`: text on a ``#`` line of a Makefile or CMakeLists.txt (no newline, no
  trailing backslash that would continue the comment);
- `latex_text`, `markdown_text`, `markdown_code`, `csv_cell`, `terminal_text`.

All of them start from `visible`: control, format (bidi overrides, zero-width) and separator
characters are shown as escapes (``\\x1b``, ``\\u202e``), so the original name stays readable
but cannot act. The functions are pure and idempotent on what opcount itself writes (plain
identifiers, numbers, code), so escaping everything a template prints changes nothing legit.
"""

from __future__ import annotations

import re
import unicodedata

__all__ = ["Escaped", "visible", "c_identifier", "c_comment", "c_string", "build_comment", "latex_text",
           "markdown_text", "markdown_code", "csv_cell", "terminal_text", "C_KEYWORDS"]


class Escaped(str):
    """Text already escaped for the output it is written to (a template prints it as is)."""


#: C99 and C11 keywords, and names a C program cannot redefine safely.
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int "
    "long register restrict return short signed sizeof static struct switch typedef union unsigned void "
    "volatile while _Alignas _Alignof _Atomic _Bool _Complex _Generic _Imaginary _Noreturn _Static_assert "
    "_Thread_local main errno asm typeof".split())

# Unicode categories that print as a glyph: letters, marks, numbers, punctuation, symbols, space.
_SHOWN = ("L", "M", "N", "P", "S")


def _escape_char(ch: str) -> str:
    code = ord(ch)
    if code < 0x100:
        return f"\\x{code:02x}"
    return f"\\u{code:04x}" if code < 0x10000 else f"\\U{code:08x}"


def _printable(ch: str) -> bool:
    if ch == " ":
        return True
    category = unicodedata.category(ch)
    return category[0] in _SHOWN and category not in ("Co", "Cn")


def visible(text, ascii_only: bool = False) -> str:
    """`text` with every character that does not print as a glyph (controls, newlines, bidi and
    other format characters, separators but the plain space) shown as an escape; with
    `ascii_only`, every non-ASCII character too."""
    text = str(text)
    if text.isascii() and text.isprintable():
        return text
    return "".join(ch if _printable(ch) and (ch.isascii() or not ascii_only) else _escape_char(ch)
                   for ch in text)


def c_identifier(name, taken=None) -> str:
    """`name` as a C identifier: letters and digits kept, ``_`` doubled, anything else ``_xHH_``
    (``_uHHHH_`` beyond Latin-1); ``x_p`` in front of a leading digit, a keyword, a reserved
    leading underscore or an empty name. Injective: two names never give one identifier.
    With `taken` (a set), the result is checked against it and added to it."""
    out = []
    for ch in str(name):
        if ch.isascii() and ch.isalnum():
            out.append(ch)
        elif ch == "_":
            out.append("__")
        else:
            code = ord(ch)
            out.append(f"_x{code:02x}_" if code < 0x100 else f"_u{code:04x}_" if code < 0x10000 else f"_U{code:08x}_")
    ident = "".join(out)
    # The encoding is a prefix code whose "_" tokens are "__", "_x", "_u", "_U": no encoded name
    # holds "_p", so the prefixed ones cannot collide with the others.
    if not ident or ident[0].isdigit() or ident[0] == "_" or ident in C_KEYWORDS:
        ident = "x_p" + ident
    if taken is not None:
        if ident in taken:
            raise ValueError(f"the C identifier {ident} is already used")
        taken.add(ident)
    return ident


_COMMENT_CLOSE = re.compile(r"\*(?=/)")
_COMMENT_OPEN = re.compile(r"/(?=\*)")


def c_comment(text) -> str:
    """`text` for the inside of a C block comment: ASCII only, no newline, ``*/`` and ``/*``
    broken by a space, a backslash shown as ``\\x5c`` (no line splice, however the line is cut)
    and ``??`` as ``?\\x3f`` (no trigraph)."""
    text = "".join("\\x5c" if ch == "\\" else visible(ch, ascii_only=True) for ch in str(text))
    text = _COMMENT_OPEN.sub("/ ", _COMMENT_CLOSE.sub("* ", text))
    return text.replace("??", "?\\x3f")


def c_string(text) -> str:
    """`text` as the body of a C string literal (without the quotes): printable ASCII as is,
    ``\\`` ``"`` and ``?`` escaped, every other byte of its UTF-8 an octal escape."""
    out = []
    for byte in str(text).encode("utf-8", "surrogatepass"):
        ch = chr(byte)
        if ch in '\\"?':
            out.append("\\" + ch)
        elif 0x20 <= byte < 0x7F:
            out.append(ch)
        else:
            out.append(f"\\{byte:03o}")
    return "".join(out)


def build_comment(text) -> str:
    """`text` for a ``#`` comment line of a Makefile or CMakeLists.txt: ASCII only, no newline,
    a backslash shown as ``\\x5c`` (make continues a comment after a trailing backslash)."""
    return "".join("\\x5c" if ch == "\\" else visible(ch, ascii_only=True) for ch in str(text))


_LATEX_SPECIAL = {"&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_", "{": r"\{", "}": r"\}",
                  "~": r"\textasciitilde{}", "^": r"\textasciicircum{}", "\\": r"\textbackslash{}",
                  "<": r"\textless{}", ">": r"\textgreater{}", "|": r"\textbar{}",
                  "µ": r"$\mu$", "η": r"$\eta$", "≤": r"$\le$", "≥": r"$\ge$", "×": r"$\times$"}


def latex_text(text) -> str:
    """`text` as LaTeX text: every special character escaped (``\\input`` prints, never runs),
    controls and newlines shown as escapes."""
    return "".join(_LATEX_SPECIAL.get(ch, ch) for ch in visible(text))


# Emphasis (* _) is only formatting and stays; what opens HTML, a link, a code span or a table
# cell is escaped. Headings, quotes and lists need a line start: no newline survives `visible`.
_MARKDOWN_SPECIAL = {"<": "&lt;", "`": "&#96;", "|": "\\|", "\\": "\\\\"}
_MARKDOWN_LINK = re.compile(r"\](?=[(\[])")


def markdown_text(text) -> str:
    """`text` as Markdown inline text: HTML, links, code spans and table cells cannot be opened
    by it; controls and newlines shown as escapes."""
    text = "".join(_MARKDOWN_SPECIAL.get(ch, ch) for ch in visible(text))
    return _MARKDOWN_LINK.sub("]\\\\", text)


def markdown_code(text) -> Escaped:
    """`text` as a whole Markdown code span, its fence longer than any run of backticks in it."""
    text = visible(text).replace("|", "\\|")  # GitHub tables split cells at "|" even in code
    longest = max((len(m) for m in re.findall(r"`+", text)), default=0)
    fence = "`" * (longest + 1)
    pad = " " if text.startswith("`") or text.endswith("`") else ""
    return Escaped(f"{fence}{pad}{text}{pad}{fence}")


_FORMULA_START = ("=", "+", "-", "@", "\t", "\r")


def csv_cell(value):
    """A CSV cell: text shown visibly, and quoted with a leading ``'`` where a spreadsheet would
    read it as a formula (``= + - @``, tab, carriage return); numbers pass unchanged."""
    if not isinstance(value, str):
        return value
    if value.startswith(_FORMULA_START) and not _numeric(value):
        return "'" + visible(value)
    return visible(value)


def _numeric(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text == "-"
    return True


def terminal_text(text) -> str:
    """`text` for a terminal: no escape sequence can reach it (ESC, BEL, bidi, newlines shown)."""
    return visible(text)
