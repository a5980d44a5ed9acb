"""The report as text: Markdown (figures linked), one self-contained HTML file (figures embedded
as base64 PNG), or LaTeX (booktabs tables, ``\\includegraphics``; compiles with pdflatex)."""

from __future__ import annotations

import base64
import html
import re

from .document import Math, Report, Table

__all__ = ["REPORT_FORMATS", "DOCUMENT_NAMES", "render"]

REPORT_FORMATS = ("markdown", "html", "latex")
#: The document's file name in the report folder, per format.
DOCUMENT_NAMES = {"markdown": "report.md", "html": "report.html", "latex": "report.tex"}


def render(report: Report, fmt: str) -> str:
    """The document text of `report` in `fmt` (one of `REPORT_FORMATS`)."""
    return {"markdown": _markdown, "html": _html, "latex": _latex}[fmt](report)


# --- Markdown ---------------------------------------------------------------------------------------


def _md_cell(cell) -> str:
    text = f"${cell.latex}$" if isinstance(cell, Math) else str(cell)
    return text.replace("|", "\\|")


def _md_table(t: Table) -> list[str]:
    out = [f"**{t.title}**", "", "| " + " | ".join(t.columns) + " |",
           "| " + " | ".join("---:" if num else "---" for num in t.numeric) + " |"]
    out += ["| " + " | ".join(_md_cell(c) for c in row) + " |" for row in t.rows]
    out += ["", *(f"- {n}" for n in t.notes), f"- regenerate: `{t.command}`", ""]
    return out


def _markdown(report: Report) -> str:
    out = [f"# {report.title}", "", *(p + "\n" for p in report.preamble)]
    for s in report.sections:
        out += [f"## {s.title}", ""]
        out += [p + "\n" for p in s.paragraphs]
        for t in s.tables:
            out += _md_table(t)
        for f in s.figures:
            out += [f"![{f.caption}]({f.file})", "", f"*{f.caption}* Regenerate: `{f.command}`", ""]
    return "\n".join(out).rstrip() + "\n"


# --- HTML -------------------------------------------------------------------------------------------

_CSS = """body{font-family:sans-serif;max-width:72rem;margin:2rem auto;padding:0 1rem;line-height:1.4}
table{border-collapse:collapse;margin:.5rem 0}th,td{border-bottom:1px solid #ccc;padding:.2rem .6rem;
vertical-align:top}th{border-bottom:2px solid #333;text-align:left}td.n,th.n{text-align:right;
font-variant-numeric:tabular-nums}code{background:#f3f3f3;padding:0 .2rem}img{max-width:100%}
figure{margin:1rem 0}figcaption{font-size:.9rem}.cmd{font-size:.85rem;color:#333}"""


def _inline(text: str) -> str:
    """Escaped text with `code` spans."""
    parts = re.split(r"`([^`]*)`", text)
    return "".join(f"<code>{html.escape(p)}</code>" if k % 2 else html.escape(p) for k, p in enumerate(parts))


def _html_cell(cell) -> str:
    return f"<code>{html.escape(cell.latex)}</code>" if isinstance(cell, Math) else _inline(str(cell))


def _html_table(t: Table) -> list[str]:
    cls = [' class="n"' if num else "" for num in t.numeric]
    out = [f"<table><caption style='text-align:left'><b>{_inline(t.title)}</b></caption><tr>"
           + "".join(f"<th{c}>{_inline(h)}</th>" for c, h in zip(cls, t.columns)) + "</tr>"]
    out += ["<tr>" + "".join(f"<td{c}>{_html_cell(v)}</td>" for c, v in zip(cls, row)) + "</tr>" for row in t.rows]
    out.append("</table><ul>" + "".join(f"<li>{_inline(n)}</li>" for n in t.notes)
               + f"<li class='cmd'>regenerate: <code>{html.escape(t.command)}</code></li></ul>")
    return out


def _html(report: Report) -> str:
    out = ["<!DOCTYPE html>", "<html lang='en'><head><meta charset='utf-8'>",
           f"<title>{html.escape(report.title)}</title><style>{_CSS}</style></head><body>",
           f"<h1>{html.escape(report.title)}</h1>", *(f"<p>{_inline(p)}</p>" for p in report.preamble)]
    for s in report.sections:
        out.append(f"<h2>{_inline(s.title)}</h2>")
        out += [f"<p>{_inline(p)}</p>" for p in s.paragraphs]
        for t in s.tables:
            out += _html_table(t)
        for f in s.figures:
            data = base64.b64encode(report.files[f.file]).decode("ascii")
            out.append(f"<figure><img alt='{html.escape(f.caption, quote=True)}' src='data:image/png;base64,{data}'>"
                       f"<figcaption>{_inline(f.caption)}<br><span class='cmd'>regenerate: "
                       f"<code>{html.escape(f.command)}</code></span></figcaption></figure>")
    out.append("</body></html>")
    return "\n".join(out) + "\n"


# --- LaTeX ------------------------------------------------------------------------------------------

_TEX_SPECIAL = {"\\": r"\textbackslash{}", "&": r"\&", "%": r"\%", "$": r"\$", "#": r"\#", "_": r"\_",
                "{": r"\{", "}": r"\}", "~": r"\textasciitilde{}", "^": r"\textasciicircum{}"}
_TEX_UNICODE = {"η": r"$\eta$", "θ": r"$\theta$", "×": r"$\times$", "→": r"$\to$", "≠": r"$\neq$",
                "≈": r"$\approx$", "≥": r"$\geq$", "≤": r"$\leq$", "·": r"$\cdot$", "µ": r"$\mu$",
                "²": r"$^2$", "₁": r"$_1$", "₂": r"$_2$", "₃": r"$_3$", "–": "--", "—": "---", "“": "``",
                "”": "''", "’": "'", "…": r"\ldots{}", "\u0308": "", "\u0307": ""}
# Combining dots (θ̈, θ̇) are written as accents on the letter before them.
_DOTTED = {"θ\u0308": r"$\ddot{\theta}$", "θ\u0307": r"$\dot{\theta}$"}


def _tex_text(text: str) -> str:
    out = []
    for k, part in enumerate(re.split(r"`([^`]*)`", text)):
        for old in _DOTTED:
            part = part.replace(old, "\x00" + str(list(_DOTTED).index(old)) + "\x00")
        esc = "".join(_TEX_SPECIAL.get(ch, _TEX_UNICODE.get(ch, ch)) for ch in part)
        for i, new in enumerate(_DOTTED.values()):
            esc = esc.replace(f"\x00{i}\x00", new)
        out.append(r"\texttt{" + esc + "}" if k % 2 else esc)
    return "".join(out)


def _tex_cell(cell) -> str:
    return f"${cell.latex}$" if isinstance(cell, Math) else _tex_text(str(cell))


def _tex_table(t: Table) -> list[str]:
    # text columns that hold sentences (status, claims, expressions) wrap; numbers never do
    spec = "".join("r" if num else ("p{5.2cm}" if h in ("status", "claim", "opcount quantity") else "l")
                   for num, h in zip(t.numeric, t.columns))
    out = [r"\begin{table}[htbp]\centering\scriptsize", r"\caption{" + _tex_text(t.title) + "}",
           r"\resizebox{\linewidth}{!}{%", r"\begin{tabular}{" + spec + "}", r"\toprule",
           " & ".join(_tex_text(h) for h in t.columns) + r" \\", r"\midrule"]
    out += [" & ".join(_tex_cell(c) for c in row) + r" \\" for row in t.rows]
    out += [r"\bottomrule", r"\end{tabular}}", r"\par\smallskip\raggedright"]
    out += [r"\textbullet~" + _tex_text(n) + r"\\" for n in t.notes]
    out += [r"\textbullet~regenerate: \texttt{" + _tex_text(t.command) + "}", r"\end{table}", ""]
    return out


def _latex(report: Report) -> str:
    # Only packages of a basic TeX install (texlive-latex-base and -recommended).
    out = [r"\documentclass[a4paper,10pt]{article}", r"\usepackage[utf8]{inputenc}",
           r"\usepackage[margin=2cm]{geometry}", r"\usepackage{booktabs}",
           r"\usepackage{graphicx}", r"\usepackage{amsmath}", r"\usepackage{float}",
           r"\title{" + _tex_text(report.title) + "}", r"\date{}", r"\begin{document}", r"\maketitle", ""]
    out += [_tex_text(p) + "\n" for p in report.preamble]
    for s in report.sections:
        out += [r"\section{" + _tex_text(s.title) + "}", ""]
        out += [_tex_text(p) + "\n" for p in s.paragraphs]
        for t in s.tables:
            out += _tex_table(t)
        for f in s.figures:
            out += [r"\begin{figure}[H]\centering", r"\includegraphics[width=\linewidth]{" + f.file + "}",
                    r"\caption{" + _tex_text(f.caption) + r" Regenerate: \texttt{" + _tex_text(f.command) + "}}",
                    r"\end{figure}", ""]
    out.append(r"\end{document}")
    return "\n".join(out) + "\n"
