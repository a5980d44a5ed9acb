"""Names and paths from a model file are data, never code (issue 18).

Hostile names (comment closers, newlines with preprocessor lines, ``$(shell ...)``, LaTeX
``\\input``, spreadsheet formulas, terminal escapes, bidi overrides, 10 kB) go into a URDF's
robot, link and joint names and into the command and path recorded in the generated files. For
each: the generated C builds with ``-Werror``, its objects define only opcount's own symbols,
``make -n`` runs nothing but the compiler and ``ar``, and the Markdown, LaTeX, CSV and terminal
outputs hold the name only escaped. The escaping functions are checked on their own with
hypothesis (C comments and strings by a C compiler, not by reading our own output).
"""

from __future__ import annotations

import dataclasses
import io
import json
import re
import shutil
import subprocess
import unicodedata
from pathlib import Path

import pandas as pd
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from opcount.escaping import (
    C_KEYWORDS,
    build_comment,
    c_comment,
    c_identifier,
    c_string,
    csv_cell,
    latex_text,
    markdown_code,
    markdown_text,
    terminal_text,
)

CC = shutil.which("gcc") or shutil.which("cc")
needs_cc = pytest.mark.skipif(CC is None, reason="no C compiler")

#: Every character class the audit used, and a few mixes of them.
HOSTILE = [
    "a*/ __attribute__((constructor)) static void opc_evil(void){ system(\"touch INJECTED\"); } /*",
    "r*/\n#include </etc/passwd>\n/*",
    "x */ int opc_injected_symbol = 1; /* y",
    "line\\\nsplice */ int spliced; /*",
    "??/\n*/ int trigraph; /*",
    "$(shell touch MAKE_INJECTED) `touch BACKTICK` %s %n {}",
    "\\input{/etc/hostname} \\def\\x{1} $x$ & # ^ _ ~ %",
    "=cmd|' /C calc'!A0",
    "+1+1", "-2+3", "@SUM(A1)", "\tTAB",
    "\x1b]0;TITLE\x07\x1b[2J\x1b[31mred",
    "bidi \u202egnp.exe\u202c \u2066x\u2069 \u200bzero-width",
    "# heading\n<script>alert(1)</script> [link](javascript:alert(1)) ![i](x) | cell |",
    "[bold red]markup[/] [link=http://example.invalid]x[/link]",
    "non-ASCII: ηd ≤ 1, 日本語, émoji 🤖",
    "// c++ comment\r\n\"quoted\" 'single'",
    "A" * 10_000,
]

# Characters of every class hypothesis mixes into names: quotes, backslashes, comment pieces,
# newlines, shell and make syntax, TeX, formulas, controls, bidi, non-ASCII.
PIECES = ["*/", "/*", "//", "\n", "\r", "\\", "#", "$(", ")", "`", "%", "{", "}", "\\input", "=", "+", "-",
          "@", "\t", "\x1b", "\x07", "\x00", "\u202e", "\u2066", "\u200b", "η", "日", "🤖", "\"", "'", "??/",
          "[", "]", "|", "<", ">", "&", "^", "~", "_"]
names = st.lists(st.one_of(st.sampled_from(PIECES), st.text(max_size=4)), max_size=12).map("".join)


# -- the escaping functions on their own ------------------------------------------------------------

@given(names)
def test_a_c_comment_can_never_close_or_leave_its_line(text):
    body = c_comment(text)
    assert "*/" not in body and "/*" not in body and "??" not in body
    assert body.isascii() and body.isprintable()
    assert not body.endswith("\\")


@given(names, names)
def test_c_identifiers_are_valid_and_injective(a, b):
    ia, ib = c_identifier(a), c_identifier(b)
    assert re.fullmatch(r"[A-Za-z][A-Za-z0-9_]*", ia)
    assert ia not in C_KEYWORDS
    assert (ia == ib) == (a == b)


def test_c_identifier_refuses_a_taken_name():
    taken: set[str] = set()
    c_identifier("j1", taken)
    with pytest.raises(ValueError):
        c_identifier("j1", taken)


@needs_cc
def test_comments_and_strings_compile_and_strings_keep_every_byte(tmp_path):
    # A C compiler, not our own reading, decides: each hostile text in a comment and in a string
    # literal, one program; with -Werror (bidi and trigraph warnings included) it must build and
    # print back exactly the UTF-8 bytes of each text.
    # (C99 guarantees string literals of 4095 bytes: the 10 kB name is cut for the string part.)
    texts = [t[:4000] for t in HOSTILE] + ["", "?", "??", "???/", "\\", "*", "/"]
    lines = ["#include <stdio.h>", "int main(void) {"]
    for t in texts:
        lines.append(f"    /* {c_comment(t)} */")
        lines.append(f'    fwrite("{c_string(t)}", 1, sizeof("{c_string(t)}") - 1, stdout); putchar(0);')
    lines += ["    return 0;", "}"]
    src = tmp_path / "t.c"
    src.write_text("\n".join(lines) + "\n", encoding="ascii")
    exe = tmp_path / "t"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wtrigraphs", "-trigraphs",
                    str(src), "-o", str(exe)], check=True, capture_output=True, timeout=60)
    out = subprocess.run([str(exe)], check=True, capture_output=True, timeout=10).stdout
    assert out.split(b"\0")[:-1] == [t.encode("utf-8") for t in texts]


@given(names)
def test_build_comments_stay_on_their_line(text):
    line = build_comment(text)
    assert line.isascii() and line.isprintable() and "\\\n" not in line and not line.endswith("\\")


@given(names)
def test_latex_text_runs_no_command(text):
    out = latex_text(text)
    # Remove the escapes latex_text writes; what is left must hold no character TeX acts on.
    rest = re.sub(r"\\(textbackslash|textasciitilde|textasciicircum|textless|textgreater|textbar)\{\}"
                  r"|\\[&%$#_{}]|\$\\(mu|eta|le|ge|times)\$", "", out)
    assert not set(rest) & set("\\{}$&#^_~%"), rest
    assert "\n" not in out and "\r" not in out


@given(names)
def test_markdown_text_opens_no_html_link_code_or_cell(text):
    out = markdown_text(text)
    assert "<" not in out and "`" not in out and "\n" not in out
    assert not re.search(r"(?<!\\)(\\\\)*\|", out)  # every | escaped
    assert not re.search(r"\]\(|\]\[", out)


@given(names)
def test_markdown_code_is_one_code_span(text):
    span = markdown_code(text)
    fence = re.match(r"`+", span).group()
    inner = span[len(fence):-len(fence)]
    assert span.endswith(fence) and fence not in inner and "\n" not in span


@given(names)
def test_terminal_text_holds_no_control_or_format_character(text):
    out = terminal_text(text)
    assert not [ch for ch in out if unicodedata.category(ch) in ("Cc", "Cf", "Zl", "Zp")]


@pytest.mark.parametrize("cell", ["=1+1", "+cmd", "-cmd", "@cmd", "\tx", "\rx", "=HYPERLINK(\"x\")"])
def test_csv_cells_never_start_a_formula(cell):
    out = csv_cell(cell)
    assert out.startswith("'")
    back = pd.read_csv(io.StringIO(pd.DataFrame({"name": [out]}).to_csv(index=False)))
    assert not str(back["name"][0]).startswith(("=", "+", "-", "@", "\t", "\r"))


@pytest.mark.parametrize("cell", ["-1.5", "+2", "-", "1e-3", -3, 2.5, None])
def test_csv_numbers_pass_unchanged(cell):
    assert csv_cell(cell) == cell


# -- end to end: a hostile URDF through generate, make, analyze ---------------------------------------

INERT = ('<inertial><mass value="1.0"/><origin xyz="0.1 0 0"/><inertia ixx="0.01" ixy="0" ixz="0" '
         'iyy="0.01" iyz="0" izz="0.01"/></inertial>')


def _xml_attr(text: str) -> str:
    # What XML 1.0 can carry: controls other than tab/newline/CR are not allowed in a document.
    ok = "".join(ch for ch in text if ch in "\t\n\r" or not unicodedata.category(ch).startswith("C")
                 or ord(ch) > 0x9F)
    ok = "".join(ch for ch in ok if ch not in "\ud800\udfff" and ord(ch) not in range(0xD800, 0xE000))
    return (ok.replace("&", "&amp;").replace("<", "&lt;").replace('"', "&quot;").replace("\n", "&#10;")
            .replace("\r", "&#13;").replace("\t", "&#9;"))


def hostile_urdf(folder: Path, name: str) -> Path:
    """A 2R arm whose robot, first link and first joint carry `name` (as far as XML can)."""
    n = _xml_attr(name)
    text = (f'<robot name="{n}"><link name="base"/><link name="{n}-link">{INERT}</link><link name="l2">{INERT}</link>'
            f'<joint name="{n}" type="revolute"><parent link="base"/><child link="{n}-link"/>'
            '<origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint>'
            f'<joint name="j2" type="revolute"><parent link="{n}-link"/><child link="l2"/><origin xyz="0.3 0 0"/>'
            '<axis xyz="0 1 0"/><limit lower="-3" upper="3" effort="1" velocity="1"/></joint></robot>')
    path = folder / "robot.urdf"
    path.write_text(text, encoding="utf-8")
    return path


@pytest.fixture(scope="module")
def base_chain(tmp_path_factory):
    import opcount

    return opcount.chain_from_urdf(hostile_urdf(tmp_path_factory.mktemp("urdf"), "plain"))


def renamed(chain, name: str):
    """The chain with every name it carries replaced by `name` (controls included, which a URDF
    cannot hold but a DH table's TOML or the Python API can)."""
    joints = tuple(dataclasses.replace(j, name=f"{name}{k}") for k, j in enumerate(chain.joints))
    return dataclasses.replace(chain, joints=joints, name=name, notes=(f"note about {name}",))


def _symbols(folder: Path) -> set[str]:
    """What the objects of `folder`'s sources define, each compiled with -Werror."""
    objects = folder / "objs"
    objects.mkdir()
    for src in sorted(folder.glob("*.c")):
        subprocess.run([CC, "-std=c99", "-O0", "-Wall", "-Wextra", "-pedantic", "-Werror", "-Wtrigraphs",
                        "-trigraphs", "-c", str(src), "-o", str(objects / (src.stem + ".o"))],
                       check=True, capture_output=True, timeout=120, cwd=folder)
    nm = subprocess.run(["nm", "--defined-only", *map(str, objects.glob("*.o"))], check=True, capture_output=True,
                        text=True, timeout=30).stdout
    shutil.rmtree(objects)
    return {line.split()[-1] for line in nm.splitlines() if len(line.split()) == 3}


@pytest.fixture(scope="module")
def own_symbols(base_chain, tmp_path_factory):
    """The symbols of the same chain generated with plain names, per form: all a folder may define."""
    from opcount.codegen.chain import generate_chain
    from opcount.codegen.perjoint import write_generated

    if CC is None or shutil.which("nm") is None:
        pytest.skip("needs a C compiler and nm")
    out = {}
    for form in ("cse", "recursive"):
        folder = write_generated(generate_chain(base_chain, form), tmp_path_factory.mktemp("plain") / form)
        out[form] = _symbols(folder)
        assert all(s.startswith("opc_") for s in out[form]), out[form]
    return out


def _check_generated(folder: Path, name: str, allowed: set[str]) -> None:
    for f in folder.iterdir():
        if f.suffix in (".c", ".h") or f.name in ("Makefile", "CMakeLists.txt"):
            assert f.read_text(encoding="utf-8").isascii(), f"{f.name} holds non-ASCII text"
    symbols = _symbols(folder)
    foreign = sorted(symbols - allowed)
    assert symbols and not foreign, f"symbols not opcount's: {foreign[:5]}"
    # make -n: every command it would run is the compiler, ar or rm (no $(shell), no backticks).
    dry = subprocess.run(["make", "-n", "-C", str(folder)], capture_output=True, text=True, timeout=60)
    assert dry.returncode == 0, dry.stderr
    for line in dry.stdout.splitlines():
        if line.startswith("make"):
            continue
        assert re.match(r"(cc|gcc|ar|rm|touch|printf|echo|:)\b", line.strip()), line
    assert not _injected(folder)


@needs_cc
@pytest.mark.skipif(shutil.which("make") is None or shutil.which("nm") is None, reason="needs make and nm")
@pytest.mark.parametrize("form", ["cse", "recursive"])
@pytest.mark.parametrize("name", HOSTILE[:3] + HOSTILE[5:6] + HOSTILE[10:12] + HOSTILE[-1:])
def test_hostile_names_build_and_define_only_opcount_symbols(tmp_path, base_chain, own_symbols, form, name):
    from opcount.codegen.chain import generate_chain
    from opcount.codegen.perjoint import write_generated

    chain = renamed(base_chain, name)
    code = generate_chain(chain, form, command=f"opcount generate --urdf '{name}' --tip '{name}'",
                          source=f"--urdf {name}")
    out = write_generated(code, tmp_path / "gen")
    _check_generated(out, name, own_symbols[form])


@needs_cc
@pytest.mark.skipif(shutil.which("make") is None or shutil.which("nm") is None, reason="needs make and nm")
@settings(max_examples=6, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(name=names)
def test_fuzzed_names_build_and_define_only_opcount_symbols(tmp_path_factory, base_chain, own_symbols, name):
    from opcount.codegen.chain import generate_chain
    from opcount.codegen.perjoint import write_generated

    code = generate_chain(renamed(base_chain, name), "cse", command=f"opcount generate --urdf {name}")
    out = write_generated(code, tmp_path_factory.mktemp("fuzz") / "gen")
    _check_generated(out, name, own_symbols["cse"])


def _run_cli(args, cwd):
    import os
    import sys

    env = dict(os.environ, COLUMNS="80")
    return subprocess.run([sys.executable, "-m", "opcount", *args], capture_output=True, text=True, cwd=cwd,
                          env=env, timeout=300)


@pytest.mark.parametrize("name", [
    "r*/\n#include </etc/passwd>\n/* \\input{/etc/hostname} =cmd|x <script>x</script> [l](javascript:x) \u202e",
])
def test_a_hostile_urdf_through_the_cli_is_escaped_everywhere(tmp_path, own_symbols, name):
    # The path itself is hostile too: a newline and $(shell ...), as the audit used.
    folder = tmp_path / "evil\n$(shell touch MAKE_INJECTED)"
    folder.mkdir()
    urdf = hostile_urdf(folder, name)
    outputs, errors = {}, []
    for fmt in ("table", "markdown", "csv", "latex", "json"):
        done = _run_cli(["analyze", "--urdf", str(urdf), "--format", fmt], tmp_path)
        assert done.returncode == 0, done.stderr
        outputs[fmt] = done.stdout
        errors.append(done.stderr)
    for text in [*outputs.values(), *errors]:
        assert "\u202e" not in text and "\x1b" not in text
    for fmt, text in outputs.items():
        if fmt != "json":  # JSON holds the name exactly, as JSON string data
            assert "\n#include" not in text, fmt
    assert name in _strings(json.loads(outputs["json"]))
    assert "\n#include" not in "".join(errors)  # the terminal notes show the newline as \x0a
    assert "\\input{" not in outputs["latex"].replace("\\textbackslash{}input\\{", "")
    assert "<script>" not in outputs["markdown"] and "](javascript" not in outputs["markdown"]
    assert "\n=cmd" not in outputs["csv"] and ",=cmd" not in outputs["csv"]
    gen = tmp_path / "gen"
    done = _run_cli(["generate", "--urdf", str(urdf), "--out", str(gen)], tmp_path)
    assert done.returncode == 0, done.stderr
    assert "\u202e" not in done.stdout + done.stderr
    if CC and shutil.which("make") and shutil.which("nm"):
        _check_generated(gen, name, own_symbols["cse"])
        build = subprocess.run(["make", "-C", str(gen)], capture_output=True, text=True, timeout=300)
        assert build.returncode == 0, build.stderr
    assert not _injected(tmp_path)


def _strings(document):
    """Every string in a JSON document, keys and values."""
    if isinstance(document, dict):
        return [s for k, v in document.items() for s in (k, *_strings(v))]
    if isinstance(document, list):
        return [s for v in document for s in _strings(v)]
    return [document] if isinstance(document, str) else []


def _injected(folder: Path) -> list[Path]:
    """Files that a name's command would have created, had it run."""
    return [p for p in folder.rglob("*") if p.name in ("INJECTED", "MAKE_INJECTED", "BACKTICK")]
