"""What the report says: every table the paper prints beside opcount's counts, and the figures.

Everything computed here comes from the public API (`analyze`, `sweep`, `fit_sweep`,
`repeated_terms`, `simulate`, `timing_sweep`, the figure builders of `opcount.plots`); the
paper's numbers come only from `opcount.report.paper` and are compared, never used.

Status of a row: ``matches`` when every printed figure equals opcount's (η_d to the two decimals
printed), else ``differs: <why>`` in one line. The reasons are worked out from the numbers (a
printed product that is not 4 × its count, a total that is not the sum of its rows, ...).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable

from ..analysis.analyze import AnalysisResult, analyze
from ..analysis.costfit import fit_sweep
from ..analysis.sweep import sweep
from ..arguments import naming, optional_callable
from ..counting.terms import repeated_terms
from ..distributed.schedules import timing_sweep
from ..distributed.timing import TimingModel
from ..model.arm import check_dof, default_arm
from ..plots.figure import figure_bytes
from ..plots.simulation import tracking_figure
from ..plots.sweep import figure_counts, figure_eta
from ..plots.timing import timing_figure
from ..simulation.controllers import CONTROLLERS
from ..simulation.simulate import Timing, default_scenario, simulate
from ..version import __version__
from . import paper
from .document import Figure, Math, Report, Section, Table

__all__ = ["build_report", "SIM_DURATION", "HOP_LATENCY", "TIME_PER_UNIT", "CORRECT_FORMS", "TERM_NAMES"]

#: Simulated seconds per accounting (the default 10 s of `opcount simulate` is not needed to see the errors).
SIM_DURATION = 2.0
#: The timing figure: 1 us per cost unit, hop latencies 0..2 x 10 us (as `opcount compare --plot`).
TIME_PER_UNIT = 1e-6
HOP_LATENCY = 1e-5
CORRECT_FORMS = ("tree", "cse", "central", "recursive")
#: opcount's names for the paper's Table 3 rows (its row 5 prints l2 where l3 is meant).
TERM_NAMES = {1: "a1x", 2: "a1y", 3: "cent_2", 4: "tang_2", 5: "tang_3", 6: "cent_3"}
_TERM_REMARKS = {
    1: "the printed θ̈₁² is θ̇₁² (centripetal); the text says 'ten times' for joint 1, the table 9",
    2: "the printed l₁θ̈ is l₁θ̈₁",
    5: "printed with l₂ where l₃ is meant",
}
_FIT_FORMS = ("paper", "tree", "cse")
_FIT_DOFS, _HOLDOUT = tuple(range(2, 7)), tuple(range(7, 13))
_OPS = ("N_A", "N_M", "C_A", "C_M", "C_T")


def _identity(iterable, total, description):
    return iterable


def _ops(r: AnalysisResult, label: str) -> tuple:
    """(adds, mults, add cost, mult cost, total cost) of one controller, or of the total row."""
    row = r.totals() if label == "total" else next(x for x in r.to_pandas().to_dict("records") if x["joint"] == label)
    return tuple(int(row[k]) for k in ("adds", "mults", "add_cost", "mult_cost", "total_cost"))


def _cell(values) -> str:
    return "—" if values is None else f"{values[0]} / {values[1]} / {values[4]}"


def _consistency(printed: dict, label: str) -> list[str]:
    """What in a printed row contradicts the paper's own rules (C_A = N_A, C_M = 4 N_M,
    C_T = C_A + C_M; the total row's counts the sums of the rows)."""
    na, nm, ca, cm, ct = printed[label]
    out = []
    if cm != 4 * nm:
        out.append(f"its C_M {cm} ≠ 4 × {nm}")
    if ct != na + 4 * nm:
        out.append(f"its C_T {ct} ≠ {na} + 4 × {nm}")
    if label == "total":
        for k, name in enumerate(_OPS[:2]):
            rows = sum(v[k] for key, v in printed.items() if key != "total")
            if rows != printed["total"][k]:
                out.append(f"its {name} {printed['total'][k]} ≠ the rows' sum {rows}")
    return out


def _row_status(printed, label, got, why_other: str = "") -> str:
    want = printed[label]
    if want == got:
        return "matches"
    text = f"differs: {want[0]} / {want[1]} printed, {got[0]} / {got[1]} counted"
    reasons = _consistency(printed, label)
    if reasons:
        text += "; the printed row is not self-consistent (" + ", ".join(reasons) + ")"
    return text + (f"; {why_other}" if why_other else "")


def _eta_status(printed: float, got: float, why: str = "") -> str:
    if round(got, 2) == printed:
        return "matches"
    return f"differs: {got:.4f} rounds to {got:.2f}, not {printed:.2f}" + (f" — {why}" if why else "")


def _counts_table(key, title, printed, reproduction: AnalysisResult, correct: dict, command: str,
                  why: dict, eta_printed: float, eta_why: str, notes=()) -> Table:
    dof = reproduction.dof
    labels = [str(j) for j in range(1, dof + 1)] + ["total"]
    rows = []
    for label in labels:
        got = _ops(reproduction, label)
        have = printed is not None and label in printed
        status = _row_status(printed, label, got, why.get(label, "")) if have else \
            "no printed value (the paper prints the 3R arm)"
        cells = [label, _cell(printed[label]) if have else "—", _cell(got), status]
        for form in CORRECT_FORMS:
            r = correct[form]
            if form == "central":
                cells.append(_cell(_ops(r, "central")) if label == "total" else "—")
            else:
                cells.append(_cell(_ops(r, label)))
        rows.append(tuple(cells))
    eta = reproduction.eta_d
    rows.append(("η_d (Eq. 6)", f"{eta_printed:.2f}" if printed is not None else "—", f"{eta:.4f}",
                 _eta_status(eta_printed, eta, eta_why) if printed is not None else
                 "no printed value (the paper prints the 3R arm)",
                 *(f"{correct[f].eta_d:.4f}" for f in CORRECT_FORMS)))
    columns = ("joint", "paper (printed)", f"opcount `{reproduction.form}`", "status",
               *(f"`{f}`" for f in CORRECT_FORMS))
    return Table(key, title, columns, tuple(rows), (False, True, True, False, True, True, True, True), command,
                 ("cells: additions / multiplications / cost (cost = adds + 4 × mults)",
                  "`central` is one controller for all joints: its figures are on the total row", *notes))


def _table1(dof, results) -> Table:
    printed = paper.TABLE1 if dof == 3 else None
    return _counts_table(
        "table1", f"Table 1: operations and cost per joint controller, {dof}R arm", printed, results["paper"],
        results, f"opcount compare --dof {dof}", {"1": "the paper's moment balance drops what links beyond i+1 "
                                                       "transmit: the correct joint 1 is the `tree` column"},
        paper.TABLE1_ETA, "",
        ("form `paper` is the paper's incomplete moment balance: its torques are wrong for N ≥ 3; the correct "
         "inlined joint-1 count of the 3R arm is `tree`'s (124 adds / 194 mults)",))


def _table4(dof, results) -> Table:
    printed = paper.TABLE4 if dof == 3 else None
    why = {}
    eta_why = ""
    if printed is not None:
        got = _ops(results["paper-terms"], "2")
        if got[:2] != printed["2"][:2]:
            t1 = paper.TABLE1["2"]
            why["2"] = (f"Table 1's {t1[0]} / {t1[1]} less Table 3's joint-2 terms is {got[0]} / {got[1]} by the "
                        f"rule that gives rows 1 and 3")
            why["total"] = "follows row 2"
        costs = [printed[j][4] for j in ("1", "2", "3")]
        eta_why = (f"follows row 2; the printed rows' own costs give ({sum(costs)}/3)/{max(costs)} = "
                   f"{sum(costs) / 3 / max(costs):.2f}")
    return _counts_table(
        "table4", f"Table 4: after computing the Table 3 terms once, {dof}R arm", printed,
        results["paper-terms"], results, f"opcount compare --dof {dof}", why, paper.TABLE4_ETA, eta_why,
        ("the paper's Table 4 does not charge the Table 3 terms at all (`paper-terms`); `cse` charges every "
         "quantity a joint computes, once",))


def _table2(sweep_result) -> Table:
    rows = []
    for n, printed in paper.TABLE2.items():
        got = sweep_result.result(n, "paper").eta_d
        rows.append((str(n), f"{printed:.2f}", f"{got:.4f}", _eta_status(printed, got),
                     *(f"{sweep_result.result(n, f).eta_d:.4f}" for f in CORRECT_FORMS)))
    return Table("table2", "Table 2: distribution effectiveness η_d against N",
                 ("N", "paper (printed)", "opcount `paper`", "status", *(f"`{f}`" for f in CORRECT_FORMS)),
                 tuple(rows), (True, True, True, False, True, True, True, True),
                 "opcount sweep --dof 2..6 --form all",
                 ("η_d = (C_Tc / N) / max_i C_Ti (Eq. 6) with C_Tc the sum of the joint costs; `central` is one "
                  "controller, so its η_d is 1/N by definition",))


def _table3(dof) -> Table:
    reproduced = {t.name: t for t in repeated_terms(dof, "paper").terms}
    correct = {t.name: t for t in repeated_terms(dof, "tree").terms}
    rows = []
    for row, printed_term, counts in paper.TABLE3:
        name = TERM_NAMES[row]
        got = reproduced.get(name)
        mine = ", ".join(map(str, got.counts)) if got else "not repeated"
        if dof != 3:
            status = "no printed value (the paper prints the 3R arm)"
        elif got is not None and tuple(got.counts) == counts:
            status = "matches" + (f" ({_TERM_REMARKS[row]})" if row in _TERM_REMARKS else "")
        else:
            status = f"differs: {mine} vs {', '.join(map(str, counts))}"
        tree = correct.get(name)
        rows.append((str(row), Math(printed_term), f"`{name}` = {got.expression if got else '—'}",
                     ", ".join(map(str, counts)) if dof == 3 else "—", mine, status,
                     ", ".join(map(str, tree.counts)) if tree else "not repeated"))
    return Table("table3", f"Table 3: repeated terms, occurrences per joint, {dof}R arm",
                 ("row", "term (printed)", "opcount quantity", "paper (printed)", "opcount `paper`", "status",
                  "`tree`"),
                 tuple(rows), (True, False, False, True, True, False, True),
                 f"opcount analyze --dof {dof} --form paper --terms",
                 ("occurrences are path counts in each joint's inlined torque; `tree`: the same quantity in the "
                  "correct torques (`opcount analyze --dof N --form tree --terms`); `cse`, `central` and "
                  "`recursive` compute every quantity once",))


def _eq3(small_sweep, fits) -> tuple[Table, Table]:
    rows = []
    for n in _FIT_DOFS:
        eq3 = sum(a * n ** k for k, a in enumerate(paper.EQ3))
        mine = small_sweep.values("paper", "n_arith")[1][small_sweep.dofs.index(n)]
        status = "matches" if round(eq3) == mine else f"differs: Eq. 3 is {eq3 / mine:.0f} × opcount's `paper` count"
        rows.append((str(n), f"{eq3:,.0f}", f"{mine:,}", status,
                     *(f"{small_sweep.values(f, 'n_arith')[1][small_sweep.dofs.index(n)]:,}" for f in CORRECT_FORMS)))
    values = Table("eq3", "Eq. 3: N_Arith (additions + multiplications, all joints) against N",
                   ("N", "Eq. 3 (printed coefficients)", "opcount `paper`", "status",
                    *(f"`{f}`" for f in CORRECT_FORMS)),
                   tuple(rows), (True, True, True, False, True, True, True, True),
                   "opcount sweep --dof 2..6 --form all",
                   (f"Eq. 3 as printed: {paper.EQ3_TEXT}; at N = 3 it gives about 123 times Table 1's own total "
                    "(128 + 204 = 332): its Fig. 3 counted something else (Maple's expanded equations), so opcount "
                    "does not try to match it",))
    coef_rows = []
    by_form = {c.label: c for c in fits}
    for k in range(len(paper.EQ3) - 1, -1, -1):
        name = f"a{k} (N^{k})" if k > 1 else ("a1 (N)" if k == 1 else "a0")
        printed = paper.EQ3[k]
        got = by_form["paper"].model("poly4").params[k]
        status = "matches" if abs(got - printed) <= 0.0005 * abs(printed) else \
            "differs: fitted to other counts (see the values above)"
        coef_rows.append((name, f"{printed:g}", f"{got:.5g}", status,
                          *(f"{by_form[f].model('poly4').params[k]:.5g}" for f in _FIT_FORMS if f != "paper")))
    coefficients = Table(
        "eq3-fit", "Eq. 3: the quartic's coefficients, fitted on N = 2..6",
        ("coefficient", "Eq. 3 (printed)", "opcount poly4 of `paper`", "status",
         *(f"poly4 of `{f}`" for f in _FIT_FORMS if f != "paper")),
        tuple(coef_rows), (False, True, True, False, True, True),
        "opcount fit --dof 2..6 --holdout 7..12 --form paper --form tree --form cse",
        ("five points fix a quartic exactly (R² = 1 whatever the data): only the held-out N = 7..12 say how well "
         "a model extrapolates; best by geometric-mean miss: "
         + ", ".join(f"`{c.label}`: {c.best}" for c in fits),))
    return values, coefficients


def _sim_commands(dof) -> str:
    return " && ".join(f"opcount simulate --dof {dof} --duration {SIM_DURATION:g} --accounting {acc}"
                       for acc in ("paper", "honest"))


def _simulation_tables(dof, runs) -> tuple[Table, Table]:
    rows = []
    for name in CONTROLLERS:
        cells = [f"`{name}`"]
        for acc in ("paper", "honest"):
            r = runs[acc]
            rms = r.rms(name)
            cells += [f"{r.run(name).td * 1e3:.4g}", "diverged" if rms is None else f"{rms:.3e}"]
        rows.append(tuple(cells))
    runs_table = Table("simulation", f"Closed loop: {dof}R arm, {SIM_DURATION:g} s, {TIME_PER_UNIT * 1e6:g} µs "
                                     f"per cost unit",
                       ("controller", "T_d (ms), paper accounting", "RMS error (rad), paper",
                        "T_d (ms), honest accounting", "RMS error (rad), honest"),
                       tuple(rows), (False, True, True, True, True),
                       _sim_commands(dof),
                       ("paper accounting: each joint evaluates its inlined `tree` torque and the central "
                        "controller pays the sum (C_Tc); honest: `cse` per joint against the shared `central` "
                        "form", "`paper` runs the paper's incomplete balance (wrong for N ≥ 3)"))
    claims = []
    for acc in ("paper", "honest"):
        r = runs[acc]
        ratio = r.run("distributed").td / r.run("central").td
        claims.append(ratio)
    status = "matches" if all(round(c, 1) == paper.SPEEDUP_CLAIM for c in claims) else (
        f"differs: the control law and the correct joint-1 tree make it {claims[0]:.2f} (paper accounting); "
        f"against the shared central controller joint 1 does all its work ({claims[1]:.2f})")
    better = []
    for acc in ("paper", "honest"):
        d, p = runs[acc].rms("distributed"), runs[acc].rms("pid")
        better.append(None if d is None or p is None else p / d)
    if all(b is not None and b > 1 for b in better):
        tracks = "matches"
    else:
        tracks = "differs: " + ", ".join(f"{acc}: {'a run diverged' if b is None else f'PID/distributed {b:.3g}'}"
                                         for acc, b in zip(("paper", "honest"), better))
    claim_rows = (
        ("T_d^d / T_c (Section 6)", f"{paper.SPEEDUP_CLAIM:g}", f"{claims[0]:.3f}", f"{claims[1]:.3f}", status),
        ("distributed tracks better than PID (Figs. 6–7)", "yes",
         *("—" if b is None else f"RMS ×{b:.3g} lower" for b in better), tracks),
    )
    claims_table = Table("claims", "The paper's claims about the closed loop",
                         ("claim", "paper", "opcount, paper accounting", "opcount, honest accounting", "status"),
                         claim_rows, (False, True, True, True, False),
                         _sim_commands(dof))
    return runs_table, claims_table


def _timing_table(dof, frame) -> Table:
    at = frame[frame["hop_latency"] == HOP_LATENCY]
    rows = tuple((f"`{f}`", f"{float(lat) * 1e6:.4g}", f"{float(per) * 1e6:.4g}")
                 for f, lat, per in zip(at["form"], at["latency"], at["period"]))
    return Table("timing", f"Latency and period at a hop latency of {HOP_LATENCY * 1e6:g} µs, {dof}R arm on a chain",
                 ("scheme", "latency (µs)", "period (µs)"), rows, (False, True, True),
                 f"opcount compare --dof {dof} --time-per-unit {TIME_PER_UNIT:g} --hop-latency {HOP_LATENCY:g}",
                 ("latency: state sampled to last torque applied; period: cycles pipelined",))


def build_report(dof: int = 3, progress: Callable[[Iterable, int, str], Iterable] | None = None) -> Report:
    """Compute everything the report shows for the `dof`-R arm (Tables 1, 3, 4 and the closed loop
    are for this arm; Table 2 and Eq. 3 are N = 2..6 as printed).

    Parameters
    ----------
    dof : int
        1..MAX_DOF; the paper prints the 3R arm, so other N have no printed values in Tables 1, 3, 4.
    progress : callable, optional
        ``progress(iterable, total, description)`` wraps the list of steps (a progress bar).

    Returns
    -------
    Report
        Its ``files`` hold the figures as PNG bytes, named as its `Figure` entries say.
    """
    with naming("dof"):
        dof = check_dof(dof)
    optional_callable("progress", progress)
    state: dict = {}
    forms = ("paper", "paper-terms", *CORRECT_FORMS)

    def counts():
        state["results"] = {f: analyze(dof, f) for f in forms}

    def small_sweep():
        state["sweep"] = sweep(range(2, 7), "all")

    def big_sweep():
        state["big"] = sweep(range(2, 13), _FIT_FORMS)
        state["fits"] = [fit_sweep(state["big"], f, "n_arith", _FIT_DOFS, _HOLDOUT) for f in _FIT_FORMS]

    def closed_loop(accounting):
        def run():
            scenario = default_scenario(default_arm(dof), duration=SIM_DURATION)
            state.setdefault("runs", {})[accounting] = simulate(scenario, CONTROLLERS, Timing(accounting))
        return run

    def timing():
        model = TimingModel(TIME_PER_UNIT, HOP_LATENCY, 0)
        grid = [2 * HOP_LATENCY * k / 10 for k in range(11)]
        state["timing"] = timing_sweep(dof, grid, model, "chain", balance=False)

    def figures():
        files = {}
        files["sweep.png"] = figure_bytes(figure_counts(state["sweep"], (), log=True))
        files["eta.png"] = figure_bytes(figure_eta(state["sweep"]))
        files["fit.png"] = figure_bytes(figure_counts(state["big"], state["fits"], log=True))
        for acc in ("paper", "honest"):
            files[f"tracking-{acc}.png"] = figure_bytes(tracking_figure(state["runs"][acc], 1e-3))
        files["timing.png"] = figure_bytes(timing_figure(
            state["timing"], f"{dof}R arm, chain, {TIME_PER_UNIT:g} s per cost unit"))
        state["files"] = {f"figures/{k}": v for k, v in files.items()}

    steps = [("counting the forms", counts), ("sweeping N = 2..6", small_sweep),
             ("sweeping N = 2..12 and fitting", big_sweep), ("closed loop, paper accounting", closed_loop("paper")),
             ("closed loop, honest accounting", closed_loop("honest")), ("timing against hop latency", timing),
             ("drawing the figures", figures)]
    for _, step in (progress or _identity)(steps, len(steps), "report"):
        step()
    return _assemble(dof, state)


def _assemble(dof: int, state: dict) -> Report:
    results = state["results"]
    eq3_values, eq3_fit = _eq3(state["sweep"], state["fits"])
    runs_table, claims_table = _simulation_tables(dof, state["runs"])
    sweep_cmd = "opcount sweep --dof 2..6 --form all --log --plot sweep.png --eta-plot eta.png"
    fit_cmd = "opcount fit --dof 2..6 --holdout 7..12 --form paper --form tree --form cse --log --plot fit.png"
    sim_cmd = (f"opcount simulate --dof {dof} --duration {SIM_DURATION:g} --accounting {{acc}} "
               f"--plot tracking-{{acc}}.png")
    timing_cmd = (f"opcount compare --dof {dof} --time-per-unit {TIME_PER_UNIT:g} --hop-latency {HOP_LATENCY:g} "
                  f"--plot timing.png")
    sections = (
        Section("Counts per joint (Section 6)", (
            "Forms: `paper` reproduces the paper's counting (its incomplete moment balance); `paper-terms` adds "
            "its Table 4 accounting (the Table 3 terms free). The physically correct figures: `tree` (each joint "
            "its correct torque, fully inlined), `cse` (each quantity once per joint), `central` (one controller, "
            "everything once), `recursive` (the Newton–Euler recursion split along the chain).",),
            (_table1(dof, results), _table3(dof), _table4(dof, results))),
        Section("Distribution effectiveness against N (Table 2)", (), (_table2(state["sweep"]),), (
            Figure("sweep", "figures/sweep.png", "Operations and cost per control cycle against N, every form, "
                   "log scale (Fig. 3 done with opcount's counts).", sweep_cmd),
            Figure("eta", "figures/eta.png", "η_d against N, every form (Table 2 is `paper`).", sweep_cmd))),
        Section("Cost model (Eq. 3)", (), (eq3_values, eq3_fit), (
            Figure("fit", "figures/fit.png", "Counts against N with the quartic (dashed) and exponential "
                   "(dotted) models fitted on N = 2..6; hollow markers: held-out N = 7..12.", fit_cmd),)),
        Section("Closed loop (Sections 5 and 7, Figs. 6–7)", (
            "The paper's figures are plots without numbers; opcount simulates the same 3R scenario (masses 10 kg, "
            "lengths 5, 6, 5 m, sinusoidal desired motion) with each controller's delay set by its cost.",),
            (runs_table, claims_table),
            tuple(Figure(f"tracking-{acc}", f"figures/tracking-{acc}.png",
                         f"Tracking and |error| per joint, {acc} accounting.", sim_cmd.format(acc=acc))
                  for acc in ("paper", "honest"))),
        Section("Timing with communication", (
            "Not in the paper: what message hops do to the distributed schemes' latency and period.",),
            (_timing_table(dof, state["timing"]),), (
            Figure("timing", "figures/timing.png", "Latency and period against hop latency, one line per form "
                   "(the command also draws the two load-balanced schedules, left out here for speed).",
                   timing_cmd),)),
    )
    preamble = (
        f"This document reproduces {paper.CITATION}, with opcount {__version__}.",
        f"Regenerate it with `opcount report --dof {dof}`. The paper's printed numbers are quoted from "
        "`opcount/report/paper.py`; every other number is computed by the command named under its table.",
        "A row's status is `matches` when every printed figure equals opcount's (η_d to the two decimals "
        "printed), else `differs` and why.",
    )
    return Report(dof, f"Reproducing “{paper.TITLE}”", preamble, sections, dict(state["files"]))
