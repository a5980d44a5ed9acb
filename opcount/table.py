"""A small column table: what every export reads, without importing pandas.

Importing pandas takes about half a second, as long as the whole count of a 7-DOF arm,
so the exports (`opcount.export`, the CLI's rendering) work on this `Table`; a result's
``to_pandas()`` is still the notebook user's view, and a DataFrame given to an export is
converted by `as_table`.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

__all__ = ["Table", "as_table"]


class Table:
    """Named columns of equal length, in order; cells are plain Python values."""

    __slots__ = ("_columns",)

    def __init__(self, columns: Mapping[str, Sequence]) -> None:
        cols = {str(name): list(values) for name, values in columns.items()}
        lengths = {len(v) for v in cols.values()}
        if len(lengths) > 1:
            raise ValueError(f"columns of unequal length: {sorted(lengths)}")
        self._columns = cols

    @classmethod
    def from_records(cls, rows: Iterable[Mapping], columns: Sequence[str] | None = None) -> Table:
        """One row per mapping; the columns are `columns` or every key in first-seen order
        (a key a row lacks is None there, as in ``pandas.DataFrame(rows)``)."""
        rows = list(rows)
        names = list(columns) if columns is not None else list(dict.fromkeys(k for r in rows for k in r))
        return cls({name: [r.get(name) for r in rows] for name in names})

    @property
    def columns(self) -> list[str]:
        return list(self._columns)

    def __len__(self) -> int:
        return len(next(iter(self._columns.values()), ()))

    @property
    def size(self) -> int:
        """Cells (rows times columns), as ``DataFrame.size``."""
        return len(self) * len(self._columns)

    def column(self, name: str) -> list:
        return list(self._columns[name])

    def row(self, i: int) -> list:
        return [values[i] for values in self._columns.values()]

    def select(self, names: Sequence[str]) -> Table:
        return Table({name: self._columns[name] for name in names})

    def to_pandas(self):
        """The same table as a DataFrame; a column holding None, or an int beyond int64, is
        of object dtype (its cells as they are, not NaN or float)."""
        import pandas as pd

        frame = pd.DataFrame(self._columns, columns=self.columns)
        for name, values in self._columns.items():
            if any(v is None or (isinstance(v, int) and abs(v) >= 2**63) for v in values):
                frame[name] = pd.Series(values, dtype=object)
        return frame


def as_table(data) -> Table:
    """`data` as a Table: a Table as is, a pandas DataFrame column by column (its index dropped)."""
    if isinstance(data, Table):
        return data
    return Table({name: [v.item() if hasattr(v, "item") else v for v in data[name].tolist()]
                  for name in data.columns})
