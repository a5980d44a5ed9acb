"""Every column and metadata key a command prints (its JSON document's keys and rows, its CSV
columns and `#` lines) is described in the one table, `opcount.columns`, and every one that
holds a number has a unit and a precision there; the JSON ``units`` block names every unit."""

from __future__ import annotations

import csv
import io
import json

import pytest
from click.testing import CliRunner

from opcount.cli import cli
from opcount.columns import column, scaled_quantity

RUNS = [
    ["analyze", "--dof", "3"],
    ["analyze", "--dof", "3", "--terms"],
    ["compare", "--dof", "3"],
    ["compare", "--dof", "3", "--time-per-unit", "1e-6", "--hop-latency", "1e-5"],
    ["sweep", "--dof", "2..4"],
    ["sweep", "--dof", "2..4", "--fit", "--holdout", "5", "--degree", "1"],
    ["fit", "--dof", "2..4", "--holdout", "5", "--degree", "1"],
    ["simulate", "--dof", "2", "--duration", "0.1", "-c", "pid", "-c", "central"],
    ["simulate", "--dof", "2", "--duration", "0.1", "-c", "pid", "--sweep-time-per-unit", "1e-6,2e-6"],
    ["derive", "--dof", "2"],
    ["messages", "--dof", "3"],
    ["messages", "--dof", "3", "--form", "central", "--topology", "bus"],
]


def _out(args, fmt):
    res = CliRunner().invoke(cli, [*args, "--format", fmt])
    assert res.exit_code == 0, res.output
    return res.stdout


def _numeric(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def printed_keys(args):
    """{key: [values]} of everything the command prints as a named column or key."""
    doc = json.loads(_out(args, "json"))
    keys: dict[str, list] = {}
    for k, v in doc.items():
        if k == "units":
            continue
        if not isinstance(v, (dict, list)):
            keys.setdefault(k, []).append(v)
        elif isinstance(v, list) and v and isinstance(v[0], dict):  # rows
            for row in v:
                for kk, vv in row.items():
                    if not isinstance(vv, (dict, list)):
                        keys.setdefault(kk, []).append(vv)
    text = _out(args, "csv")
    meta = [line[2:] for line in text.splitlines() if line.startswith("# ") and not line.startswith("# note:")]
    for line in meta:
        key, _, value = line.partition(": ")
        keys.setdefault(key, []).append(_number(value))
    body = "\n".join(line for line in text.splitlines() if not line.startswith("#"))
    rows = list(csv.reader(io.StringIO(body)))
    header = [h.split(" [")[0] for h in rows[0]]
    if "quantity" in header:  # rows are quantities (compare): the row names are the keys
        q = header.index("quantity")
        for r in rows[1:]:
            keys.setdefault(r[q], []).extend(_number(x) for i, x in enumerate(r) if i != q)
    else:
        for i, h in enumerate(header):
            keys.setdefault(h, []).extend(_number(r[i]) for r in rows[1:])
    return doc, keys


def _number(text: str):
    try:
        return int(text)
    except ValueError:
        try:
            return float(text)
        except ValueError:
            return text


@pytest.mark.parametrize("args", RUNS, ids=" ".join)
def test_every_printed_key_has_a_unit_and_a_precision(args):
    doc, keys = printed_keys(args)
    undescribed = sorted(k for k in keys if not column(k).description)
    assert not undescribed, f"not in opcount.columns: {undescribed}"
    for key, values in keys.items():
        if not any(_numeric(v) for v in values):
            continue
        c = column(key)
        if c.identifier:  # joint 1, link 2: names of rows
            continue
        assert c.unit is not None, f"{key} holds numbers but has no unit"
        # a precision: the quantity's own decimals, or the table's (times and angles share one)
        assert c.places is not None or scaled_quantity(key) or c.unit == "s", f"{key}: no precision"
        if c.unit not in ("count", "1"):
            assert doc["units"].get(key) == c.unit or key not in doc, f"{key}: units block"


def test_the_table_names_no_unit_twice():
    from opcount.columns import COLUMNS, csv_header

    for name in [*COLUMNS, "ts_ms", "td_ms"]:
        unit = column(name).unit
        assert not (csv_header(name).endswith("]") and name.endswith(f"_{unit}")), csv_header(name)
    assert csv_header("td_ms") == "td_ms" and csv_header("latency") == "latency [s]"
