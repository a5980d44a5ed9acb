"""Test helpers for generated C: a real C parser's operator count and a sanitizer driver.

`c_operation_counts` preprocesses a generated .c file with the system compiler
(against two-line stand-ins for <math.h> and <string.h>, because pycparser cannot read glibc's
headers) and walks pycparser's AST: every binary + - * / is one operation, unary
minus is free, calls are listed by name. The sines and cosines a function evaluates
(``trig``) are its sin/cos calls plus the values its batch calls ask for: ``opc_sincos_n(n,
...)`` computes 2n, ``opc_sin_n(n, ...)`` and ``opc_cos_n(n, ...)`` n each (n must be a literal).
Nothing here reads opcount's counts.
"""

from __future__ import annotations

import re
import subprocess
from collections import Counter
from pathlib import Path

from pycparser import c_ast, c_parser

MATH_STUB = "double sin(double);\ndouble cos(double);\n"
STRING_STUB = "typedef unsigned long size_t;\nvoid *memcpy(void *, const void *, size_t);\n"
ARITH = {"+": "adds", "-": "adds", "*": "mults", "/": "divs"}
#: Calls a generated function may make: each is a number of sine/cosine values per count of n.
TRIG_CALLS = {"sin": None, "cos": None, "opc_sincos_n": 2, "opc_sin_n": 1, "opc_cos_n": 1}


class _FunctionCounter(c_ast.NodeVisitor):
    def __init__(self) -> None:
        self.ops: Counter = Counter()
        self.calls: Counter = Counter()
        self.decls: list[str] = []
        self.other_ops: Counter = Counter()
        self.trig = 0

    def visit_BinaryOp(self, node):
        if node.op in ARITH:
            self.ops[ARITH[node.op]] += 1
        else:
            self.other_ops[node.op] += 1
        self.generic_visit(node)

    def visit_Assignment(self, node):
        if node.op != "=":
            self.other_ops[node.op] += 1  # a += would hide an addition
        self.generic_visit(node)

    def visit_UnaryOp(self, node):
        if node.op not in ("-", "&", "*", "sizeof"):
            self.other_ops[node.op] += 1
        self.generic_visit(node)

    def visit_FuncCall(self, node):
        name = node.name.name
        self.calls[name] += 1
        if name in ("sin", "cos"):
            self.trig += 1
        elif TRIG_CALLS.get(name):
            n = node.args.exprs[0]
            assert isinstance(n, c_ast.Constant) and n.type == "int", f"{name}: n is not a literal"
            self.trig += TRIG_CALLS[name] * int(n.value)
        self.generic_visit(node)

    def visit_Decl(self, node):
        if node.name is not None:
            self.decls.append(node.name)
        self.generic_visit(node)


def preprocess(path: Path, workdir: Path) -> str:
    stub = workdir / "stub_include"
    stub.mkdir(exist_ok=True)
    (stub / "math.h").write_text(MATH_STUB)
    (stub / "string.h").write_text(STRING_STUB)
    done = subprocess.run(
        ["cc", "-E", "-P", "-nostdinc", "-I", str(stub), "-I", str(path.parent), str(path)],
        capture_output=True, text=True, check=True,
    )
    return done.stdout


def c_operation_counts(path: Path, workdir: Path) -> dict[str, dict]:
    """Per function defined in `path`: adds, mults, divs, calls, declared locals, other operators."""
    ast = c_parser.CParser().parse(preprocess(path, workdir), filename=str(path))
    out = {}
    for ext in ast.ext:
        if isinstance(ext, c_ast.FuncDef):
            v = _FunctionCounter()
            v.visit(ext.body)
            out[ext.decl.name] = {
                "adds": v.ops["adds"], "mults": v.ops["mults"], "divs": v.ops["divs"],
                "calls": dict(v.calls), "trig": v.trig, "locals": v.decls, "other_ops": dict(v.other_ops),
            }
    return out


_HEADER = re.compile(r"opcount-counts(?: (\w+))?: adds=(\d+) mults=(\d+) divs=(\d+) trig=(\d+)"
                     r" control_adds=(\d+) control_mults=(\d+)")


def header_counts(text: str) -> dict[str | None, dict]:
    """The machine-readable count lines of a file's header comment, keyed by function (None: the file's one)."""
    out = {}
    for m in _HEADER.finditer(text):
        keys = ("adds", "mults", "divs", "trig", "control_adds", "control_mults")
        out[m.group(1)] = dict(zip(keys, map(int, m.groups()[1:])))
    return out


def driver_source(dof: int) -> str:
    """A C main(): reads m, l, kp, kv, q, qd, q_des, qd_des, qdd_des, qdd, g from stdin,
    prints every function's torques."""
    reads = "\n".join(
        f'    for (i = 0; i < OPC_DOF; ++i) {{ if (scanf("%lf", &{name}[i]) != 1) return 1; }}'
        for name in ("p.m", "p.l", "k.kp", "k.kv", "in.q", "in.qd", "in.q_des", "in.qd_des", "in.qdd_des", "qdd")
    )
    joints = "\n".join(
        f'    printf("%.17g\\n", opc_joint_{i}_control(&p, &k, &in));' for i in range(1, dof + 1)
    )
    return f"""#include <stdio.h>
#include "opcount_arm.h"
int main(void)
{{
    opc_arm_params p; opc_gains k; opc_inputs in; double qdd[OPC_DOF], tau[OPC_DOF]; int i;
{reads}
    if (scanf("%lf", &p.g) != 1) return 1;
    opc_inverse_dynamics(&p, in.q, in.qd, qdd, tau);
    for (i = 0; i < OPC_DOF; ++i) printf("%.17g\\n", tau[i]);
    opc_central_control(&p, &k, &in, tau);
    for (i = 0; i < OPC_DOF; ++i) printf("%.17g\\n", tau[i]);
{joints}
    return 0;
}}
"""
