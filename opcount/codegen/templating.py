"""The Jinja2 environment both C generators render with: templates from the installed
``opcount.templates`` package, an undefined variable an error, newlines as written."""

from __future__ import annotations

from importlib import resources

import jinja2

__all__ = ["template_environment"]


def template_environment() -> jinja2.Environment:
    folder = resources.files("opcount.templates")

    def load(name: str) -> str | None:
        path = folder / name
        return path.read_text(encoding="utf-8") if path.is_file() else None

    return jinja2.Environment(loader=jinja2.FunctionLoader(load), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True, autoescape=False)
