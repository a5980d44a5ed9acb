"""The package reads as its pipeline: every import, late ones included, points to the same
stage or an earlier one, and no modules import each other in a circle.

The graph is built from the source with `ast`, not by importing anything.
"""

from __future__ import annotations

import ast
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "opcount"

#: The stages in pipeline order; a module may import its own stage and those before it.
STAGES = ("base", "model", "dynamics", "counting", "analysis", "distributed", "codegen", "simulation",
          "plots", "report", "cli", "api")
BASE_MODULES = {"opcount.errors", "opcount.export", "opcount.table", "opcount.version", "opcount.columns",
                "opcount.quiet", "opcount.atomic", "opcount.interrupts", "opcount.paths", "opcount.escaping",
                "opcount.arguments"}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def stage_of(module: str) -> str:
    if module in BASE_MODULES:
        return "base"
    if module in ("opcount", "opcount.__main__", "opcount.entry"):
        return "api"
    sub = module.split(".")[1]
    if sub not in STAGES:
        raise AssertionError(f"{module} belongs to no stage: add it to STAGES or BASE_MODULES")
    return sub


def modules() -> dict[str, Path]:
    return {module_name(p): p for p in PACKAGE.rglob("*.py")}


def imports_of(path: Path, known: set[str]) -> set[str]:
    """Every opcount module `path` imports, at any depth of the file (functions included)."""
    here = module_name(path)
    package = here if path.name == "__init__.py" else here.rpartition(".")[0]
    found: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text(), str(path))):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names if a.name in known)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[: len(base) - node.level + 1]
                target = ".".join(base + ([node.module] if node.module else []))
            else:
                target = node.module or ""
            for a in node.names:  # `from pkg import mod` names the module, `from mod import f` the module
                if f"{target}.{a.name}" in known:
                    found.add(f"{target}.{a.name}")
                elif target in known:
                    found.add(target)
    found.discard(here)
    return found


def graph() -> dict[str, set[str]]:
    mods = modules()
    known = set(mods)
    return {m: imports_of(p, known) for m, p in mods.items()}


def test_every_module_has_a_stage():
    for m in modules():
        stage_of(m)


def test_no_import_from_a_later_stage():
    upward = []
    for m, targets in graph().items():
        for t in targets:
            if t == "opcount" and m.startswith("opcount.cli"):
                continue  # the package docstring/version only: see test below
            if STAGES.index(stage_of(t)) > STAGES.index(stage_of(m)):
                upward.append(f"{m} ({stage_of(m)}) imports {t} ({stage_of(t)})")
    assert not upward, "imports against the pipeline:\n" + "\n".join(sorted(upward))


def test_no_import_circles():
    g = graph()
    index, low, stack, on_stack, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on_stack.add(v)
        for w in g.get(v, ()):
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                cycles.append(sorted(comp))

    limit = sys.getrecursionlimit()
    sys.setrecursionlimit(max(limit, 10_000))
    try:
        for v in g:
            if v not in index:
                visit(v)
    finally:
        sys.setrecursionlimit(limit)
    assert not cycles, "import circles:\n" + "\n".join(" <-> ".join(c) for c in cycles)


def test_readme_names_the_stages_in_order():
    text = (ROOT / "README.md").read_text()
    section = text[text.index("## Architecture"):]
    present = [s for s in STAGES if (PACKAGE / s / "__init__.py").exists()]
    named = [s for s in present if re.search(rf"`opcount/{s}/`", section)]
    positions = [section.index(f"`opcount/{s}/`") for s in named]
    assert named == present, f"README architecture section names {named}, the package has {present}"
    assert positions == sorted(positions)


HEAVY = ("sympy", "pandas", "scipy", "matplotlib")


@pytest.mark.parametrize("argv", [["--help"], ["--version"]])
def test_help_and_version_import_no_heavy_library(argv):
    code = (
        "import sys\nfrom opcount.cli import main\nsys.argv = ['opcount', *sys.argv[1:]]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        f"bad = sorted(m for m in sys.modules if m.split('.')[0] in {HEAVY!r})\n"
        "print('HEAVY', ' '.join(sorted({m.split('.')[0] for m in bad})))\n"
    )
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True).stdout
    assert out.strip().splitlines()[-1] == "HEAVY", out


def test_listed_summaries_are_the_commands_own_first_lines():
    from opcount.cli import COMMANDS, cli

    for name, summary in COMMANDS.items():
        help_text = cli.get_command(None, name).help or ""
        assert " ".join(help_text.split("\n\n")[0].split()) == summary, name


def test_every_subpackage_is_installed():
    # CI installs non-editable: a subpackage missing from pyproject's list is missing from the wheel.
    import tomllib

    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {module_name(p) for p in PACKAGE.rglob("__init__.py")}
    assert found <= listed, f"not in pyproject's packages: {sorted(found - listed)}"


@pytest.mark.parametrize("argv", [["analyze", "--dof", "3"], ["analyze", "--dh", "docs/puma560.toml"],
                                  ["analyze", "--dof", "3", "--format", "json"]])
def test_analyze_needs_no_pandas(argv):
    """pandas costs about half a second to import, as much as counting a 7-DOF arm: the analyze
    table, Markdown and JSON paths run on opcount.table.Table."""
    code = (
        "import sys\nfrom opcount.cli import main\nsys.argv = ['opcount', *sys.argv[1:]]\n"
        "try:\n    main()\nexcept SystemExit:\n    pass\n"
        "print('PANDAS', 'pandas' in sys.modules)\n"
    )
    out = subprocess.run([sys.executable, "-c", code, *argv], capture_output=True, text=True, check=True,
                         cwd=ROOT).stdout
    assert out.strip().splitlines()[-1] == "PANDAS False", out
