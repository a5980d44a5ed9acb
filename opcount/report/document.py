"""The report as data: sections of paragraphs, tables and figures, before any format is chosen."""

from __future__ import annotations

from dataclasses import dataclass, field

__all__ = ["Math", "Table", "Figure", "Section", "Report"]


@dataclass(frozen=True)
class Math:
    """A cell or phrase in LaTeX math (the paper's own notation); rendered per format."""

    latex: str


@dataclass(frozen=True)
class Table:
    """One table: header, rows of cells (str or `Math`), which columns are numeric (right-aligned),
    and the `opcount` command that prints its opcount figures."""

    key: str
    title: str
    columns: tuple[str, ...]
    rows: tuple[tuple, ...]
    numeric: tuple[bool, ...]
    command: str
    notes: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        assert len(self.numeric) == len(self.columns)
        assert all(len(r) == len(self.columns) for r in self.rows), self.key

    def statuses(self) -> list[str]:
        """The status column, if the table has one."""
        if "status" not in self.columns:
            return []
        k = self.columns.index("status")
        return [r[k] for r in self.rows]


@dataclass(frozen=True)
class Figure:
    """A figure file (in the report folder), its caption and the command that redraws it."""

    key: str
    file: str
    caption: str
    command: str


@dataclass(frozen=True)
class Section:
    title: str
    paragraphs: tuple[str, ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()


@dataclass(frozen=True)
class Report:
    """Everything the report says, and the figure files it refers to (name -> PNG bytes)."""

    dof: int
    title: str
    preamble: tuple[str, ...]
    sections: tuple[Section, ...]
    files: dict = field(default_factory=dict, repr=False)

    def tables(self) -> list[Table]:
        return [t for s in self.sections for t in s.tables]

    def figures(self) -> list[Figure]:
        return [f for s in self.sections for f in s.figures]
