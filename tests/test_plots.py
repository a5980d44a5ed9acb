"""`opcount.plots`: labelled figures with legends outside the data, log scales where values span
decades, coinciding lines shown and named, long series decimated, readable ticks, valid PNG and
SVG files written atomically, and every command that writes a plot saying so."""

import xml.etree.ElementTree as ET
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from click.testing import CliRunner

from opcount.analysis.costfit import fit_sweep
from opcount.analysis.sweep import sweep
from opcount.cli import cli
from opcount.errors import InvalidInputError
from opcount.plots.figure import MAX_POINTS, mark_coincident, minmax_indices, new_figure
from opcount.plots.simulation import sweep_figure, tracking_figure
from opcount.plots.sweep import check_plot_path, figure_counts, figure_eta, save_figure
from opcount.plots.timing import timing_figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def swept():
    return sweep("2..9", ["tree", "paper", "cse"])


@pytest.fixture(scope="module")
def fits(swept):
    return [fit_sweep(swept, f, "n_arith", range(2, 7), range(7, 10)) for f in swept.forms]


def _legend_texts(fig):
    (legend,) = fig.legends  # one figure legend, outside the axes
    return [t.get_text() for t in legend.get_texts()]


def _assert_legend_outside(fig):
    """The figure legend's box overlaps no axes' box (drawn, in display pixels)."""
    fig.canvas.draw()  # lay the figure out at its own dpi
    renderer = fig.canvas.get_renderer()
    box = fig.legends[0].get_window_extent(renderer)
    for ax in fig.axes:
        assert not box.overlaps(ax.get_window_extent(renderer)), ax.get_title()


def _assert_ticks_apart(fig):
    """No two tick labels of one axis overlap, on any axes."""
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            boxes = [t.get_window_extent(renderer) for t in axis.get_ticklabels() if t.get_visible() and t.get_text()]
            for k, a in enumerate(boxes):
                for b in boxes[k + 1:]:
                    assert not a.overlaps(b), (ax.get_title(), axis.axis_name)


def test_counts_figure_labels_legend_fits(swept, fits):
    fig = figure_counts(swept, fits, log=True)
    ops, cost = fig.axes
    assert "operations per control cycle" in ops.get_ylabel()
    assert "cost units" in cost.get_ylabel()
    for ax in (ops, cost):
        assert "degrees of freedom" in ax.get_xlabel()
        assert ax.get_title() and ax.get_yscale() == "log"
    assert set(swept.forms) <= set(_legend_texts(fig))
    assert {"poly4 fitted on N=2..6", "exp fitted on N=2..6", "counted, held out"} <= set(_legend_texts(fig))
    _assert_legend_outside(fig)
    assert fig.get_suptitle()
    # per form: counted line + held-out markers + two model curves on the operations panel
    assert len(ops.get_lines()) == 4 * len(swept.forms)
    assert len(cost.get_lines()) == len(swept.forms)  # counts only: no cost fits given


def test_counts_figure_log_by_default_linear_on_request(swept):
    assert {ax.get_yscale() for ax in figure_counts(swept).axes} == {"log"}  # tree spans four decades
    fig = figure_counts(swept, quantities=("cost",), log=False)
    assert len(fig.axes) == 1 and fig.axes[0].get_yscale() == "linear"
    with pytest.raises(InvalidInputError):
        figure_counts(swept, quantities=("bogus",))


def test_eta_figure(swept):
    fig = figure_eta(swept)
    (ax,) = fig.axes
    assert "η_d" in ax.get_ylabel() and "degrees of freedom" in ax.get_xlabel() and ax.get_title()
    assert set(swept.forms) <= set(_legend_texts(fig))
    _assert_legend_outside(fig)
    paper = next(line for line in ax.get_lines() if line.get_label() == "paper")
    assert [round(y, 2) for y in paper.get_ydata()[:5]] == [0.64, 0.66, 0.69, 0.72, 0.75]  # Table 2


def test_png_and_svg_files(swept, fits, tmp_path):
    png = save_figure(figure_counts(swept, fits), tmp_path / "c.png")
    assert png.read_bytes()[:8] == PNG_MAGIC
    svg = save_figure(figure_eta(swept), tmp_path / "e.SVG")
    root = ET.parse(svg).getroot()
    assert root.tag.endswith("svg")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["c.png", "e.SVG"]  # no temporary files left


def test_bad_plot_paths_leave_files_alone(swept, tmp_path):
    keep = tmp_path / "keep.jpg"  # a format the plots do not write
    keep.write_text("precious")
    for bad in (keep, tmp_path / "x", tmp_path / "missing" / "x.png", tmp_path):
        with pytest.raises(InvalidInputError):
            check_plot_path(bad)
        with pytest.raises(InvalidInputError):
            save_figure(figure_eta(swept), bad)
    assert keep.read_text() == "precious"


def test_cli_plots(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    res = runner.invoke(cli, ["sweep", "--dof", "2..6", "--form", "paper", "--form", "tree", "--fit",
                              "--holdout", "7,8", "--plot", "s.svg", "--eta-plot", "eta.png", "--log",
                              "--format", "csv"], catch_exceptions=False)
    assert res.exit_code == 0, res.stderr
    assert ET.parse("s.svg").getroot().tag.endswith("svg")
    assert (tmp_path / "eta.png").read_bytes()[:8] == PNG_MAGIC
    assert "wrote s.svg" in res.stderr and "wrote eta.png" in res.stderr
    res = runner.invoke(cli, ["fit", "--plot", "f.png"], catch_exceptions=False)
    assert res.exit_code == 0 and (tmp_path / "f.png").read_bytes()[:8] == PNG_MAGIC
    assert "wrote f.png" in res.stderr


def test_cli_linear_option(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    res = CliRunner().invoke(cli, ["sweep", "--dof", "2..3", "--form", "cse", "--linear", "--plot", "s.png"],
                             catch_exceptions=False)
    assert res.exit_code == 0 and "note: wrote s.png" in res.stderr
    res = CliRunner().invoke(cli, ["sweep", "--dof", "2..3", "--linear"])
    assert res.exit_code == 2 and "--linear only changes --plot" in res.stderr


def test_cli_compare_and_simulate_say_they_wrote(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    runner = CliRunner()
    res = runner.invoke(cli, ["compare", "--dof", "2", "--hop-latency", "1e-5", "--form", "cse", "--form",
                              "recursive", "--plot", "c.png"], catch_exceptions=False)
    assert res.exit_code == 0 and "note: wrote c.png" in res.stderr
    res = runner.invoke(cli, ["simulate", "--duration", "0.1", "-c", "distributed", "--plot", "t.png",
                              "--csv", "t.csv"], catch_exceptions=False)
    assert res.exit_code == 0 and "note: wrote t.png" in res.stderr and "note: wrote t.csv" in res.stderr
    res = runner.invoke(cli, ["simulate", "--duration", "0.1", "-c", "distributed", "--sweep-time-per-unit",
                              "1e-6,2e-6", "--plot", "s.png"], catch_exceptions=False)
    assert res.exit_code == 0 and "note: wrote s.png" in res.stderr


# --- shared helpers ------------------------------------------------------------------------------


def test_minmax_indices_bounded_and_keeps_extremes():
    rng = np.random.default_rng(1)
    y = np.cumsum(rng.normal(size=476_191))
    y[123_457] = 1e6  # a lone spike must survive
    y[400_001] = -1e6
    keep = minmax_indices(y, 2000)
    assert len(keep) <= 2000 and np.all(np.diff(keep) > 0)
    assert keep[0] == 0 and keep[-1] == len(y) - 1
    assert {123_457, 400_001} <= set(keep.tolist())
    # every stretch's extremes: the decimated curve's range equals the full one's
    assert y[keep].min() == y.min() and y[keep].max() == y.max()
    assert list(minmax_indices(np.arange(10.0), 2000)) == list(range(10))  # short: whole


def test_mark_coincident_restyles_and_names():
    fig = new_figure(4, 3)
    ax = fig.add_subplot()
    x = np.linspace(0, 1, 50)
    ax.plot(x, x ** 2, "o-", label="central")
    ax.plot(x, x ** 2 * (1 + 1e-12), "o-", label="recursive")  # equal to rounding
    ax.plot(x, x ** 2 + 0.01, "o-", label="cse")  # close, not identical
    found = mark_coincident(ax)
    assert found == {"recursive": "central"}
    central, recursive, cse = ax.get_lines()
    assert recursive.get_linestyle() != central.get_linestyle() and recursive.get_markerfacecolor() == "none"
    assert recursive.get_zorder() > central.get_zorder() and cse.get_linestyle() == "-"


# --- sweep figure with central and recursive (identical counts) ------------------------------------


def test_counts_figure_names_identical_forms():
    result = sweep("2..5", ["cse", "central", "recursive"])
    fig = figure_counts(result)
    texts = _legend_texts(fig)
    assert "recursive (identical to central)" in texts and "central" in texts
    _assert_legend_outside(fig)


# --- timing figure ---------------------------------------------------------------------------------


def _timing_table():
    hops = np.linspace(0, 2e-5, 5)
    rows = []
    for form, latency, period in (("cse", 1.6e-4 + 2 * hops, 1.63e-4 + 0 * hops),
                                  ("central", 1.63e-4 + 4 * hops, 1.63e-4 + 0 * hops),
                                  ("recursive", 1.63e-4 + 4 * hops, 7.2e-5 + 0 * hops)):
        rows += [{"form": form, "hop_latency": h, "latency": la, "period": p}
                 for h, la, p in zip(hops, latency, period, strict=True)]
    return pd.DataFrame(rows)


def test_timing_figure_units_coincidence_legend_ticks():
    fig = timing_figure(_timing_table(), "3R arm")
    latency, period = fig.axes
    assert latency.get_yscale() == "log" and "(µs)" in latency.get_ylabel() and "(µs)" in latency.get_xlabel()
    texts = _legend_texts(fig)
    assert "recursive (= central in latency)" in texts  # periods differ
    assert "central (= cse in period)" in texts
    _assert_legend_outside(fig)
    _assert_ticks_apart(fig)


# --- simulation figures ----------------------------------------------------------------------------


@pytest.fixture(scope="module")
def honest_run():
    from opcount.cli.options import arm_from_options
    from opcount.simulation import simulate as sim

    scenario = sim.default_scenario(arm_from_options(3, None, None, None, None), 0.5)  # the paper's 3R arm
    return sim.simulate(scenario, ("distributed", "central", "pid"), sim.Timing("honest"), backend="python")


def test_tracking_figure_leads_with_errors(honest_run):
    fig = tracking_figure(honest_run)
    n = honest_run.scenario.arm.dof
    errors, angles = fig.axes[:n], fig.axes[n:]
    assert len(fig.axes) == 2 * n  # n error panels, n desired-vs-actual panels; not 4 n + n
    top = max(ax.get_position().y0 for ax in angles)
    for ax in errors:
        assert ax.get_yscale() == "log" and "|e" in ax.get_title()
        assert ax.get_position().y0 > top  # the errors come first
    for ax in angles:
        assert "desired" in ax.get_title()
    pid = honest_run.run("pid")
    assert len(pid.times) > 10 * MAX_POINTS  # 21 µs sampling: many samples ...
    assert max(len(line.get_xdata()) for ax in fig.axes for line in ax.get_lines()) <= MAX_POINTS  # ... few drawn
    texts = _legend_texts(fig)
    assert any(t.startswith("central") and "identical to distributed" in t for t in texts)
    assert not any(t.startswith("pid") and "identical" in t for t in texts)
    _assert_legend_outside(fig)
    _assert_ticks_apart(fig)


def _sweep_stub(values):
    rows = []
    for tpu in values:
        for name, cost in (("distributed", 900), ("central", 1364)):
            td = cost * tpu
            rows.append({"time_per_unit": tpu, "controller": name, "ts_ms": td * 1e3, "td_ms": td * 1e3,
                         "cost": cost, "rms_error": 0.05 * td, "max_error": 0.1 * td, "status": "ok"})
    frame = pd.DataFrame(rows)
    return SimpleNamespace(to_pandas=lambda: frame, scenario=SimpleNamespace(arm=SimpleNamespace(dof=3)),
                           timing=SimpleNamespace(accounting="paper"))


@pytest.mark.parametrize("values", [(1e-6, 1.3e-6, 1.6e-6, 2e-6), (1e-7, 1e-6, 1e-5, 1e-4)])
def test_sweep_figure_ticks_never_collide(values):
    fig = sweep_figure(_sweep_stub(values))
    assert {ax.get_yscale() for ax in fig.axes} == {"log"}
    assert "x: diverged" not in fig.get_suptitle()  # nothing diverged
    _assert_legend_outside(fig)
    _assert_ticks_apart(fig)


def test_the_n_axis_shows_whole_numbers():
    # N is a number of joints: the sweep figures' N axes have no 2.5 or 3.5 ticks.
    from opcount.analysis.sweep import sweep
    from opcount.plots.sweep import figure_counts, figure_eta

    result = sweep([2, 3, 4, 5, 6], ["tree"])
    for fig in (figure_counts(result, [], True), figure_eta(result)):
        for ax in fig.axes:
            ticks = [float(t) for t in ax.get_xticks()]
            if ticks and ax.get_xlabel().startswith("N"):
                assert all(t.is_integer() for t in ticks), ticks
