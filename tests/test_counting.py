"""Propagated counts against counts of the fully inlined expression, and exactness for large N."""

import pytest
import sympy as sp
from oracles import naive_count

from opcount import analyze
from opcount.counting.ops import count_ops, occurrences, tree_counts
from opcount.dynamics.newton_euler import derive_program


@pytest.mark.parametrize("dof", [1, 2, 3, 4])
@pytest.mark.parametrize("variant", ["correct", "paper"])
def test_propagated_equals_inlined_tree(dof, variant):
    program = derive_program(dof, variant)
    counts = tree_counts(program)
    for tau in program.outputs:
        expr = program.inline(tau)
        assert naive_count(expr) == (counts[tau].adds, counts[tau].mults)


def test_count_ops_conventions():
    x, y, z = sp.symbols("x y z")
    assert count_ops(x + y + z) == count_ops(x - y - z)
    assert (count_ops(x - y).adds, count_ops(x - y).mults) == (1, 0)
    assert count_ops(-x * y).mults == 1  # unary minus free
    assert count_ops(x**2).mults == 1
    assert count_ops(2 * x * y).mults == 2  # a coefficient other than +-1 is a factor
    assert count_ops(1 / x).divs == 1


def test_large_n_counts_are_exact_integers_beyond_2_64():
    r = analyze(40, form="tree")
    adds = r.controllers[0].ops.adds
    assert isinstance(adds, int) and adds > 2**64
    # Top-down check: sum over quantities of (occurrences in tau_1) x (own operations).
    program = derive_program(40)
    tau1 = program.outputs[0]
    occ = occurrences(program, tau1)
    total = sum(occ.get(q.symbol, 0) * count_ops(q.expr).adds for q in program.quantities)
    assert total == adds
    assert isinstance(r.to_dict()["joints"][0]["adds"], int)




def test_table3_occurrences():
    program = derive_program(3, "paper")
    expected = {
        "a1x": (9, 7, 2),
        "a1y": (10, 7, 2),
        "cent_2": (4, 3, 1),
        "tang_2": (5, 4, 1),
        "tang_3": (2, 2, 1),
        "cent_3": (1, 1, 0),
    }
    for name, counts in expected.items():
        sym = program[name].symbol
        got = tuple(occurrences(program, tau).get(sym, 0) for tau in program.outputs)
        assert got == counts, name
    # Table 3's terms are what the names say.
    S = {s.name: s for s in program.inputs}
    assert sp.simplify(program.inline(program["a1x"].symbol) - (-S["l1"] * S["qd1"] ** 2 + S["s1"] * S["g"])) == 0
    assert sp.simplify(program.inline(program["a1y"].symbol) - (S["l1"] * S["qdd1"] + S["c1"] * S["g"])) == 0
