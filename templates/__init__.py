"""Jinja2 skeletons of the generated C files (installed as ``opcount.templates``)."""
