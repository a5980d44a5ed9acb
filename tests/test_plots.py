"""`opcount.plots.sweep`: labelled figures with legends, valid PNG and SVG files written atomically."""

import xml.etree.ElementTree as ET

import pytest
from click.testing import CliRunner

from opcount.analysis.costfit import fit_sweep
from opcount.analysis.sweep import sweep
from opcount.cli import cli
from opcount.errors import InvalidInputError
from opcount.plots.sweep import check_plot_path, figure_counts, figure_eta, save_figure

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"


@pytest.fixture(scope="module")
def swept():
    return sweep("2..9", ["tree", "paper", "cse"])


@pytest.fixture(scope="module")
def fits(swept):
    return [fit_sweep(swept, f, "n_arith", range(2, 7), range(7, 10)) for f in swept.forms]


def _legend_texts(ax):
    legend = ax.get_legend()
    assert legend is not None
    return [t.get_text() for t in legend.get_texts()]


def test_counts_figure_labels_legend_fits(swept, fits):
    fig = figure_counts(swept, fits, log=True)
    ops, cost = fig.axes
    assert "operations per control cycle" in ops.get_ylabel()
    assert "cost units" in cost.get_ylabel()
    for ax in (ops, cost):
        assert "degrees of freedom" in ax.get_xlabel()
        assert ax.get_title() and ax.get_yscale() == "log"
        assert set(swept.forms) <= set(_legend_texts(ax))
    assert {"poly4 fitted on N=2..6", "exp fitted on N=2..6", "counted, held out"} <= set(_legend_texts(ops))
    assert fig.get_suptitle()
    # per form: counted line + held-out markers + two model curves on the operations panel
    assert len(ops.get_lines()) == 4 * len(swept.forms)
    assert len(cost.get_lines()) == len(swept.forms)  # counts only: no cost fits given


def test_counts_figure_linear_and_one_panel(swept):
    fig = figure_counts(swept, quantities=("cost",))
    assert len(fig.axes) == 1 and fig.axes[0].get_yscale() == "linear"
    with pytest.raises(InvalidInputError):
        figure_counts(swept, quantities=("bogus",))


def test_eta_figure(swept):
    fig = figure_eta(swept)
    (ax,) = fig.axes
    assert "η_d" in ax.get_ylabel() and "degrees of freedom" in ax.get_xlabel() and ax.get_title()
    assert set(swept.forms) <= set(_legend_texts(ax))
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
