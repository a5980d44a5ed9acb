"""Independent checks of opcount written from the paper alone, using only opcount's public API.

Nothing here reads opcount's derivation or counting code. Three references are built in this file:

* a Lagrangian (Euler-Lagrange with SymPy) of the planar N-R arm with a point mass at each link tip,
  gravity along -y, giving tau(q, qd, qdd) and M(q) for N = 1..4;
* a hand-written Newton-Euler recursion (Craig's moment balance, planar, point mass at the tip) on a
  tiny expression tree of binary operations, with its own operation counter using the paper's
  convention (binary +/- is one addition, binary * one multiplication, x^2 one multiplication,
  unary minus and sin/cos free);
* the paper's own figures (Table 1, Table 2, Eq. 6).

opcount is exercised as a black box: ``PlanarArm(...).inverse_dynamics``, ``evaluate.mass_matrix``
and ``opcount analyze --format json`` through click's CliRunner.
"""

from __future__ import annotations

import functools
import json
import math
from dataclasses import dataclass

import numpy as np
import pytest
import sympy as sp
from click.testing import CliRunner
from hypothesis import given, settings
from hypothesis import strategies as st

from opcount import PlanarArm, inverse_dynamics
from opcount.cli import cli
from opcount.dynamics.evaluate import mass_matrix

# ---------------------------------------------------------------------------------------------
# 1. Lagrangian reference
# ---------------------------------------------------------------------------------------------


@functools.cache
def lagrangian(n: int):
    """Euler-Lagrange torques and mass matrix of the planar n-R arm, lambdified.

    Returns ``(tau_fn, mass_fn)`` with ``tau_fn(q, qd, qdd, m, l, g)`` and ``mass_fn(q, m, l)``.
    """
    q = sp.symbols(f"q1:{n + 1}")
    qd = sp.symbols(f"qd1:{n + 1}")
    qdd = sp.symbols(f"qdd1:{n + 1}")
    m = sp.symbols(f"m1:{n + 1}")
    l = sp.symbols(f"l1:{n + 1}")
    g = sp.Symbol("g")

    kinetic = sp.Integer(0)
    potential = sp.Integer(0)
    x = y = angle = sp.Integer(0)
    for k in range(n):
        # Forward kinematics: the k-th point mass sits at the tip of link k.
        angle = angle + q[k]
        x = x + l[k] * sp.cos(angle)
        y = y + l[k] * sp.sin(angle)
        xdot = sum(sp.diff(x, q[j]) * qd[j] for j in range(n))
        ydot = sum(sp.diff(y, q[j]) * qd[j] for j in range(n))
        kinetic += m[k] * (xdot**2 + ydot**2) / 2
        potential += m[k] * g * y  # gravity along -y
    lag = kinetic - potential

    tau = []
    for i in range(n):
        p_i = sp.diff(lag, qd[i])
        # d/dt through q(t) and qd(t): the Lagrangian has no explicit time dependence.
        ddt = sum(sp.diff(p_i, q[j]) * qd[j] + sp.diff(p_i, qd[j]) * qdd[j] for j in range(n))
        tau.append(ddt - sp.diff(lag, q[i]))
    mass = [[sp.diff(kinetic, qd[i], qd[j]) for j in range(n)] for i in range(n)]

    tau_fn = sp.lambdify((q, qd, qdd, m, l, g), tau, "numpy")
    mass_fn = sp.lambdify((q, m, l), mass, "numpy")
    return tau_fn, mass_fn


def random_case(rng: np.random.Generator, n: int):
    masses = rng.uniform(0.1, 20.0, n)
    lengths = rng.uniform(0.1, 3.0, n)
    g = float(rng.uniform(0.0, 20.0))
    q = rng.uniform(-np.pi, np.pi, n)
    qd = rng.uniform(-3.0, 3.0, n)
    qdd = rng.uniform(-5.0, 5.0, n)
    return masses, lengths, g, q, qd, qdd


def rel_err(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    return float(np.max(np.abs(a - b)) / max(1.0, float(np.max(np.abs(b)))))


SAMPLES = 15


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_inverse_dynamics_matches_lagrangian(n):
    tau_fn, _ = lagrangian(n)
    rng = np.random.default_rng(1000 + n)
    for _ in range(SAMPLES):
        masses, lengths, g, q, qd, qdd = random_case(rng, n)
        expected = np.array(tau_fn(q, qd, qdd, masses, lengths, g), float)
        arm = PlanarArm(list(masses), list(lengths), g)
        for form in ("tree", "cse", "central"):
            got = inverse_dynamics(arm, list(q), list(qd), list(qdd), form=form)
            assert rel_err(got, expected) < 1e-9, (form, got, expected)


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_paper_form_against_lagrangian(n):
    """The paper's moment balance is exact for N <= 2, wrong at joint 1 for N >= 3."""
    tau_fn, _ = lagrangian(n)
    rng = np.random.default_rng(2000 + n)
    for _ in range(SAMPLES):
        masses, lengths, g, q, qd, qdd = random_case(rng, n)
        expected = np.array(tau_fn(q, qd, qdd, masses, lengths, g), float)
        paper = inverse_dynamics(PlanarArm(list(masses), list(lengths), g), list(q), list(qd), list(qdd), form="paper")
        scale = max(1.0, float(np.max(np.abs(expected))))
        if n <= 2:
            assert rel_err(paper, expected) < 1e-9
        else:
            assert abs(paper[0] - expected[0]) > 1e-6 * scale, (paper, expected)
            # The last two joints see no force from beyond link i+1, so the paper is right there.
            assert rel_err(paper[-2:], expected[-2:]) < 1e-9


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_mass_matrix_matches_lagrangian(n):
    _, mass_fn = lagrangian(n)
    rng = np.random.default_rng(3000 + n)
    for _ in range(SAMPLES):
        masses, lengths, g, q, _, _ = random_case(rng, n)
        expected = np.array(mass_fn(q, masses, lengths), float)
        got = np.asarray(mass_matrix(PlanarArm(list(masses), list(lengths), g), list(q)), float)
        assert got.shape == (n, n)
        assert rel_err(got, expected) < 1e-9
        assert np.allclose(got, got.T, rtol=0, atol=1e-12 * max(1.0, np.abs(got).max()))
        assert np.all(np.linalg.eigvalsh((got + got.T) / 2) > 0)


# ---------------------------------------------------------------------------------------------
# 2. Hand-written Newton-Euler on a binary expression tree, with its own counter
# ---------------------------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Sym:
    name: str


@dataclass(frozen=True, eq=False)
class Op:
    kind: str  # "+", "-", "*", "sq", "neg"
    args: tuple


def add(a, b):
    return Op("+", (a, b))


def sub(a, b):
    return Op("-", (a, b))


def mul(a, b):
    return Op("*", (a, b))


def sq(a):
    return Op("sq", (a,))


# One addition per binary +/-, one multiplication per binary * and per square; unary minus free.
_COST = {"+": (1, 0), "-": (1, 0), "*": (0, 1), "sq": (0, 1), "neg": (0, 0)}


def count(node, memo: dict) -> tuple[int, int]:
    """(additions, multiplications) of the fully inlined tree under ``node``.

    Shared sub-nodes are counted once per occurrence (the tree is inlined), but the count of each
    node is computed once and propagated, so the tree is never expanded.
    """
    if isinstance(node, Sym):
        return (0, 0)
    key = id(node)
    if key not in memo:
        a, m = _COST[node.kind]
        for arg in node.args:
            ca, cm = count(arg, memo)
            a, m = a + ca, m + cm
        memo[key] = (a, m)
    return memo[key]


def value(node, env: dict, memo: dict) -> float:
    if isinstance(node, Sym):
        return env[node.name]
    key = id(node)
    if key not in memo:
        v = [value(arg, env, memo) for arg in node.args]
        memo[key] = {
            "+": lambda: v[0] + v[1],
            "-": lambda: v[0] - v[1],
            "*": lambda: v[0] * v[1],
            "sq": lambda: v[0] * v[0],
            "neg": lambda: -v[0],
        }[node.kind]()
    return memo[key]


@functools.cache
def hand_newton_euler(n: int, variant: str) -> tuple:
    """Joint torques of the planar n-R arm as expression trees.

    Frame i rides on link i with x along the link; the point mass m_i is at the tip, so the
    centre of mass and the next joint coincide: P_c = P_{i+1} = l_i x. Gravity enters as an
    upward base acceleration g. Inputs s_i, c_i are sin/cos of q_i (free).

    Outward:  omega_i = omega_{i-1} + qd_i,  alpha_i = alpha_{i-1} + qdd_i,
              p_i = R_i^T a_{i-1} (joint-i acceleration in frame i),
              a_i = p_i + alpha_i z x l_i x + omega_i z x (omega_i z x l_i x)
                  = (p_ix - l_i omega_i^2, p_iy + l_i alpha_i),   F_i = m_i a_i.
    Inward (Craig): f_i = R_{i+1} f_{i+1} + F_i,
              n_i = n_{i+1} + P_c x F_i + P_{i+1} x R_{i+1} f_{i+1}
                  = n_{i+1} + l_i F_iy + l_i (R_{i+1} f_{i+1})_y,   tau_i = n_i.
    ``variant="paper"`` replaces the transmitted force f_{i+1} by m_{i+1} a_{i+1} in n_i;
    ``"paper-terms"`` does too and takes the paper's Table 3 terms as given symbols.
    """
    S = lambda name, i: Sym(f"{name}{i}")
    g = Sym("g")
    s = [None] + [S("s", i) for i in range(1, n + 1)]
    c = [None] + [S("c", i) for i in range(1, n + 1)]
    m = [None] + [S("m", i) for i in range(1, n + 1)]
    l = [None] + [S("l", i) for i in range(1, n + 1)]

    omega = [None] * (n + 1)
    alpha = [None] * (n + 1)
    ax = [None] * (n + 1)
    ay = [None] * (n + 1)
    for i in range(1, n + 1):
        if i == 1:
            omega[i], alpha[i] = S("qd", 1), S("qdd", 1)
            px, py = mul(s[1], g), mul(c[1], g)  # R_1^T (0, g)
        else:
            omega[i] = add(omega[i - 1], S("qd", i))
            alpha[i] = add(alpha[i - 1], S("qdd", i))
            px = add(mul(c[i], ax[i - 1]), mul(s[i], ay[i - 1]))
            py = sub(mul(c[i], ay[i - 1]), mul(s[i], ax[i - 1]))
        if variant == "paper-terms" and i == 1:  # Table 3's terms, taken as already computed
            ax[i], ay[i] = Sym("a1x"), Sym("a1y")
        elif variant == "paper-terms":
            ax[i], ay[i] = sub(px, Sym(f"l{i}w{i}^2")), add(py, Sym(f"l{i}dw{i}"))
        else:
            ax[i] = sub(px, mul(l[i], sq(omega[i])))
            ay[i] = add(py, mul(l[i], alpha[i]))
    Fx = [None] + [mul(m[i], ax[i]) for i in range(1, n + 1)]
    Fy = [None] + [mul(m[i], ay[i]) for i in range(1, n + 1)]

    def rotate(i, vx, vy):  # R_i v: a vector of frame i expressed in frame i-1
        return sub(mul(c[i], vx), mul(s[i], vy)), add(mul(s[i], vx), mul(c[i], vy))

    fx, fy = Fx[n], Fy[n]
    moment = mul(l[n], Fy[n])
    tau = [moment]
    for i in range(n - 1, 0, -1):
        if variant in ("paper", "paper-terms"):
            _, ry = rotate(i + 1, Fx[i + 1], Fy[i + 1])
        else:
            rx, ry = rotate(i + 1, fx, fy)
            fx, fy = add(rx, Fx[i]), add(ry, Fy[i])
        moment = add(add(moment, mul(l[i], Fy[i])), mul(l[i], ry))
        tau.append(moment)
    return tuple(reversed(tau))


def test_counter_convention():
    a, b, x = Sym("a"), Sym("b"), Sym("x")
    assert count(add(a, b), {}) == (1, 0) and count(sub(a, b), {}) == (1, 0)
    assert count(mul(a, b), {}) == (0, 1) and count(sq(x), {}) == (0, 1)
    assert count(Op("neg", (mul(a, b),)), {}) == (0, 1)  # unary minus is free
    shared = mul(a, b)
    assert count(add(shared, shared), {}) == (1, 2)  # inlined: a shared node counts per occurrence


def distinct_count(roots) -> tuple[int, int]:
    """(additions, multiplications) when every distinct node under `roots` is computed once:
    what a controller pays that evaluates these torques with nothing recomputed."""
    seen, adds, mults, stack = set(), 0, 0, list(roots)
    while stack:
        node = stack.pop()
        if isinstance(node, Sym) or id(node) in seen:
            continue
        seen.add(id(node))
        a, m = _COST[node.kind]
        adds, mults = adds + a, mults + m
        stack.extend(node.args)
    return adds, mults


def hand_counts(n: int, variant: str) -> list[tuple[int, int]]:
    memo: dict = {}
    return [count(t, memo) for t in hand_newton_euler(n, variant)]


def hand_torques(n, variant, masses, lengths, g, q, qd, qdd):
    env = {"g": g}
    for i in range(n):
        env.update({f"s{i + 1}": math.sin(q[i]), f"c{i + 1}": math.cos(q[i]), f"qd{i + 1}": qd[i],
                    f"qdd{i + 1}": qdd[i], f"m{i + 1}": masses[i], f"l{i + 1}": lengths[i]})
    memo: dict = {}
    return np.array([value(t, env, memo) for t in hand_newton_euler(n, variant)])


@pytest.mark.parametrize("n", [1, 2, 3, 4])
def test_hand_newton_euler_is_the_lagrangian(n):
    """The hand-written recursion that is counted below is itself checked against Euler-Lagrange."""
    tau_fn, _ = lagrangian(n)
    rng = np.random.default_rng(4000 + n)
    for _ in range(SAMPLES):
        masses, lengths, g, q, qd, qdd = random_case(rng, n)
        expected = np.array(tau_fn(q, qd, qdd, masses, lengths, g), float)
        assert rel_err(hand_torques(n, "correct", masses, lengths, g, q, qd, qdd), expected) < 1e-9
        paper = hand_torques(n, "paper", masses, lengths, g, q, qd, qdd)
        if n <= 2:
            assert rel_err(paper, expected) < 1e-9
        else:
            assert abs(paper[0] - expected[0]) > 1e-6 * max(1.0, float(np.max(np.abs(expected))))


def test_hand_counts_reproduce_table_1():
    correct = hand_counts(3, "correct")
    paper = hand_counts(3, "paper")
    # Table 1, joints 2 and 3: the same under either moment balance.
    assert correct[1:] == paper[1:] == [(50, 78), (14, 22)]
    # The correct joint 1, with the force transmitted from links 2 and 3.
    assert correct[0] == (124, 194)
    # The paper's joint 1: f_2 replaced by m_2 a_2.
    assert paper[0] == (64, 104)
    # Table 1 costs (add 1, mul 4) and totals.
    costs = [a + 4 * m for a, m in paper]
    assert costs == [480, 362, 102] and sum(costs) == 944


@pytest.fixture(scope="module")
def analyze_json():
    runner = CliRunner()

    @functools.cache
    def run(dof, form, add_cost="1", mul_cost="4"):
        res = runner.invoke(cli, ["analyze", "--dof", str(dof), "--form", form, "--add-cost", str(add_cost),
                                  "--mul-cost", str(mul_cost), "--format", "json"], catch_exceptions=False)
        assert res.exit_code == 0, res.output
        return json.loads(res.stdout)

    return run


def joint_ops(doc):
    return [(j["adds"], j["mults"]) for j in doc["joints"]]


def test_cli_reports_table_1(analyze_json):
    paper = analyze_json(3, "paper")
    tree = analyze_json(3, "tree")
    assert joint_ops(paper) == [(64, 104), (50, 78), (14, 22)]
    assert joint_ops(tree) == [(124, 194), (50, 78), (14, 22)]
    assert [j["total_cost"] for j in paper["joints"]] == [480, 362, 102]
    assert paper["centralized_cost"] == 944 and paper["max_joint_cost"] == 480
    assert round(paper["eta_d"], 2) == 0.66


@pytest.mark.parametrize("n", [1, 2, 3, 4, 5, 6])
@pytest.mark.parametrize("form", ["tree", "paper", "paper-terms"])
def test_cli_counts_equal_hand_counts(analyze_json, n, form):
    variant = "correct" if form == "tree" else form
    assert joint_ops(analyze_json(n, form)) == hand_counts(n, variant)


@pytest.mark.parametrize("n", [10, 25, 40])
@pytest.mark.parametrize("form", ["tree", "paper"])
def test_large_n_counts_equal_hand_counts(analyze_json, n, form):
    # Exact integers (the tree's pass 2**64 by N = 40) from two independent propagations.
    hand = hand_counts(n, "correct" if form == "tree" else "paper")
    assert joint_ops(analyze_json(n, form)) == hand
    if form == "tree" and n == 40:
        assert hand[0][0] > 2**64


def test_hand_counts_reproduce_table_4():
    # Table 3's terms (a1x, a1y, l_i w_i^2, l_i dw_i for i >= 2) taken as given, paper balance.
    counts = hand_counts(3, "paper-terms")
    assert counts[0] == (30, 40) and counts[2] == (6, 8)
    # The paper prints 24/32 for joint 2 (C_M as 12, a total as 30): no set of these rules gives
    # it; the rules that give rows 1 and 3 give 23/29.
    assert counts[1] == (23, 29)


@pytest.mark.parametrize("n", range(1, 13))
def test_cli_shared_counts_equal_hand_dag_counts(analyze_json, n):
    """`cse`: each joint pays every distinct node of its own torque once; `central`: every
    distinct node of all torques once. Counted here on the hand-built trees."""
    taus = hand_newton_euler(n, "correct")
    assert joint_ops(analyze_json(n, "cse")) == [distinct_count([t]) for t in taus]
    assert joint_ops(analyze_json(n, "central")) == [distinct_count(taus)]
    if n == 3:  # the 3R costs other tests and the README quote
        assert [a + 4 * m for a, m in (distinct_count([t]) for t in taus)] == [163, 125, 79]


@pytest.mark.parametrize("n, eta", [(2, 0.64), (3, 0.66), (4, 0.69), (5, 0.72), (6, 0.75)])
def test_table_2_from_cli(analyze_json, n, eta):
    # The hand count gives Table 2 too, so the paper's figures follow from its own convention.
    assert round(eta_from_counts(hand_counts(n, "paper"), 1, 4)[0], 2) == eta
    doc = analyze_json(n, "paper")
    assert round(doc["eta_d"], 2) == eta
    assert abs(doc["eta_d"] - eta) <= 0.005


def eta_from_counts(counts, add_cost, mul_cost):
    costs = [add_cost * a + mul_cost * m for a, m in counts]
    return (sum(costs) / len(costs)) / max(costs), costs


@pytest.mark.parametrize("n", [2, 3])
@pytest.mark.parametrize("form", ["tree", "paper"])
@pytest.mark.parametrize("weights", [(2, 3), (1, 1), (3, 7)])
def test_eta_d_other_weights_against_hand_counts(analyze_json, n, form, weights):
    add_cost, mul_cost = weights
    eta, costs = eta_from_counts(hand_counts(n, "correct" if form == "tree" else "paper"), add_cost, mul_cost)
    doc = analyze_json(n, form, str(add_cost), str(mul_cost))
    assert [j["total_cost"] for j in doc["joints"]] == costs
    assert doc["centralized_cost"] == sum(costs)
    assert math.isclose(doc["eta_d"], eta, rel_tol=1e-12)


# ---------------------------------------------------------------------------------------------
# 3. Properties from the paper's definitions (Table 1 columns, Eq. 6)
# ---------------------------------------------------------------------------------------------

FORMS_UNDER_TEST = ["tree", "paper", "paper-terms", "cse", "central"]


def check_eta_definition(doc, n, form, add_cost, mul_cost):
    joints = doc["joints"]
    for j in joints:
        # C_A = N_A * add cost, C_M = N_M * mul cost, C_T = C_A + C_M (Table 1 columns).
        assert j["add_cost"] == add_cost * j["adds"]
        assert j["mult_cost"] == mul_cost * j["mults"]
        assert j["total_cost"] == j["add_cost"] + j["mult_cost"]
    costs = [j["total_cost"] for j in joints]
    c_tc = sum(costs)
    assert doc["centralized_cost"] == c_tc
    assert doc["max_joint_cost"] == max(costs)
    eta = (c_tc / n) / max(costs)  # Eq. 6
    assert math.isclose(doc["eta_d"], eta, rel_tol=1e-12)
    assert doc["eta_d"] <= 1 + 1e-12
    if form == "central":
        assert len(joints) == 1
        assert math.isclose(doc["eta_d"], 1 / n, rel_tol=1e-12)
    else:
        assert [j["joint"] for j in joints] == list(range(1, n + 1))


@settings(max_examples=40, deadline=None)
@given(
    n=st.integers(1, 15),
    form=st.sampled_from(FORMS_UNDER_TEST),
    add_cost=st.integers(1, 20),
    mul_cost=st.integers(1, 20),
)
def test_eta_d_definition(analyze_json, n, form, add_cost, mul_cost):
    check_eta_definition(analyze_json(n, form, str(add_cost), str(mul_cost)), n, form, add_cost, mul_cost)


def test_paper_terms_single_link():
    # Was a KeyError('a1x') traceback: a1x is pruned for N = 1 (no torque uses it).
    res = CliRunner().invoke(cli, ["analyze", "--dof", "1", "--form", "paper-terms", "--format", "json"],
                             catch_exceptions=False)
    assert res.exit_code == 0, res.output
    check_eta_definition(json.loads(res.stdout), 1, "paper-terms", 1, 4)
