"""opcount.table.Table: the exports read it exactly as they read the same pandas DataFrame."""

import io

import pandas as pd
import pytest

from opcount.export import display_columns, to_csv, to_latex, to_markdown
from opcount.table import Table, as_table

ROWS = [
    {"joint": "1", "adds": 124, "mults": 194, "total_cost": 900, "eta_d": 0.7813, "latency": 2.5e-6},
    {"joint": "2", "adds": 2**70, "mults": 3, "total_cost": None, "eta_d": 1.0, "latency": 1e-3},
    {"joint": "total", "adds": 7, "mults": 0, "total_cost": 12, "eta_d": float("nan"), "latency": 0.0},
]


def test_from_records_keeps_order_and_fills_missing_keys_with_none():
    t = Table.from_records([{"a": 1, "b": 2}, {"b": 3, "c": 4}])
    assert t.columns == ["a", "b", "c"]
    assert t.column("a") == [1, None] and t.column("c") == [None, 4]
    assert t.row(1) == [None, 3, 4] and len(t) == 2 and t.size == 6
    assert t.select(["c", "a"]).columns == ["c", "a"]


def test_unequal_columns_are_refused():
    with pytest.raises(ValueError):
        Table({"a": [1, 2], "b": [1]})


def test_to_pandas_keeps_exact_python_values():
    frame = Table.from_records(ROWS).to_pandas()
    assert list(frame.columns) == list(ROWS[0])
    assert frame["adds"].tolist()[1] == 2**70  # beyond int64: object column, exact
    assert frame["total_cost"].tolist()[1] is None  # a missing cell stays None, not NaN
    assert frame["mults"].dtype.kind == "i"


@pytest.mark.parametrize("export", [to_markdown, to_latex])
def test_text_exports_equal_those_of_the_dataframe(export):
    frame = pd.DataFrame({name: pd.Series([r[name] for r in ROWS], dtype=object) for name in ROWS[0]})
    assert export(Table.from_records(ROWS)) == export(frame)
    assert display_columns(as_table(frame)) == display_columns(frame)


def test_csv_of_a_table_reads_back_with_pandas():
    text = to_csv(Table.from_records(ROWS), {"eta_d": 0.5}, ["a note"])
    back = pd.read_csv(io.StringIO(text), comment="#", dtype=str, keep_default_na=False)
    assert back["joint"].tolist() == ["1", "2", "total"]
    assert back["adds"].tolist() == ["124", str(2**70), "7"]
    cost = next(c for c in back.columns if c.startswith("total_cost"))
    assert back[cost].tolist() == ["900", "", "12"]
    assert text.startswith("# eta_d: 0.5\n# note: a note\n")
