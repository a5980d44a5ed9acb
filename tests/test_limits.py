"""Bounded at the documented limits: progress where work is long, caches that let go, bounded searches."""

from __future__ import annotations

import gc
import weakref

from click.testing import CliRunner

from opcount.cli import cli


class _Spy:
    def __init__(self):
        self.calls = []

    def __call__(self, iterable, total, description):
        self.calls.append((description, total))
        return iterable


def test_repeated_terms_reports_progress():
    from opcount.counting.terms import repeated_terms

    spy = _Spy()
    report = repeated_terms(4, "paper", progress=spy)
    assert ("counting occurrences", 4) in spy.calls
    assert any(d == "finding repeated terms" and n > 4 for d, n in spy.calls)
    report.to_pandas(progress=spy)
    assert ("printing terms", len(report.terms)) in spy.calls


def test_cli_analyze_terms_and_derive_show_progress(monkeypatch):
    spy = _Spy()
    monkeypatch.setattr("opcount.cli.analyze.track", spy)
    monkeypatch.setattr("opcount.cli.derive.track", spy)
    assert CliRunner().invoke(cli, ["analyze", "--dof", "3", "--terms", "--format", "csv"]).exit_code == 0
    assert {d for d, _ in spy.calls} >= {"counting occurrences", "finding repeated terms", "printing terms"}
    result = CliRunner().invoke(cli, ["derive", "--dof", "3"])
    assert result.exit_code == 0 and sum(line.startswith("tau_") for line in result.output.splitlines()) == 3
    assert ("inlining torques", 3) in spy.calls


def test_a_sweep_releases_the_programs_of_earlier_n():
    # derive_program is cached, but not without bound: after a sweep to N = 14 the N = 2 program is gone.
    import opcount
    from opcount.dynamics.newton_euler import derive_program

    first = weakref.ref(derive_program(2))
    opcount.sweep(list(range(3, 15)), "tree")
    gc.collect()
    assert first() is None


def test_the_sweep_partition_search_is_bounded(monkeypatch):
    # With communication costs beyond N = 6 every trial builds a whole plan: at most 24 per pass
    # (2 passes) per start, not ~4N; before, N = 200 took 24 minutes.
    from opcount.distributed import loadbalance
    from opcount.distributed.timing import TimingModel

    built = [0]
    real = loadbalance.build_plan

    def counting(*args, **kwargs):
        built[0] += 1
        return real(*args, **kwargs)

    monkeypatch.setattr(loadbalance, "build_plan", counting)
    candidates = loadbalance.sweep_candidates(16, TimingModel(1, 1, 0, 1, 4))
    assert len(candidates) == 2
    assert built[0] <= 2 * (2 * loadbalance._TRIALS_PER_PASS + 1)


def test_a_huge_table_is_printed_as_markdown(capsys):
    # rich needs minutes and gigabytes for analyze --terms at N = 200 (~800,000 cells)
    import pandas as pd

    from opcount.cli.render import RICH_MAX_CELLS, emit

    frame = pd.DataFrame({f"c{k}": range(RICH_MAX_CELLS // 10 + 1) for k in range(10)})
    emit(frame, {}, "table", None)
    out, err = capsys.readouterr()
    assert out.lstrip("| ").startswith("c0") and "printed as Markdown" in err
    emit(frame.head(3), {}, "table", None)
    out, err = capsys.readouterr()
    assert not out.startswith("|") and "c9" in out and err == ""
