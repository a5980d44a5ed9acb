"""The Jinja2 environment both C generators render with: templates from the installed
``opcount.templates`` package, an undefined variable an error, newlines as written.

Every value a template prints goes through the escaping of its output (`opcount.escaping`):
C comments' for ``*.c``/``*.h``, a build file's comment line for the Makefile, ``*.mk`` and
CMakeLists.txt, Markdown's for ``*.md``. What opcount writes (identifiers, numbers, code)
passes unchanged; text from a model file (names, paths) cannot become code there. A value
already escaped for its place (`Escaped`, e.g. a Markdown code span) prints as is."""

from __future__ import annotations

from importlib import resources

import jinja2

from ..escaping import Escaped, build_comment, c_comment, markdown_code, markdown_text

__all__ = ["template_environment", "escaping_for"]


def escaping_for(template_name: str):
    """The escape function for what the template `template_name` writes."""
    stem = template_name.removesuffix(".j2")
    if stem.endswith((".c", ".h")):
        return c_comment
    if stem.endswith(".md"):
        return markdown_text
    if stem.endswith(("Makefile", "CMakeLists.txt", ".mk")):
        return build_comment
    raise ValueError(f"no escaping is defined for the template {template_name}")


@jinja2.pass_context
def _finalize(context, value):
    if isinstance(value, Escaped) or not isinstance(value, str):
        return value
    return escaping_for(context.name)(value)


def template_environment() -> jinja2.Environment:
    folder = resources.files("opcount.templates")

    def load(name: str) -> str | None:
        path = folder / name
        return path.read_text(encoding="utf-8") if path.is_file() else None

    env = jinja2.Environment(loader=jinja2.FunctionLoader(load), undefined=jinja2.StrictUndefined,
                             keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False,
                             finalize=_finalize)
    env.filters["md_code"] = markdown_code  # a whole code span: {{ command | md_code }}
    return env
