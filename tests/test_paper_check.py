"""The check against the paper (the package derive/paper/).

The verdicts are re-verified here independently of the check's own derivation: the
21 quantities are derived again with the articulated-body algorithm (closed_forms.py
uses CRBA + RNEA and a block solve), simplified with plain sympy, and compared with the
printed formulas by a separate zero test on the circle c6^2 + s6^2 = 1.
"""
from __future__ import annotations

import io
import json
from contextlib import redirect_stdout

import numpy as np
import pytest
import sympy as sp

from derive import dynamics as dyn
from derive.model import build_tree, load_model
from derive.paper import (check, circle, closed_forms, config, conventions, diagnoses, edits, formula, numeric,
                          printed, report, search)

S = printed.SYMBOLS
c6, s6 = S["c6"], S["s6"]
KEYS = ["name", "verdict", "correction", "rel_error_as_printed", "rel_error_after_correction"]
PARAMETERS = {"m1", "m6", "l6", "Ix1", "Iy1", "Iz1", "Iy6"}


# --- an independent derivation and zero test --------------------------------------
def aba_closed_forms(model):
    """The paper's split by dynamics.aba on symbols, simplified by sympy.cancel."""
    tree = build_tree(model, symbolic=True)
    q6 = sp.Symbol("q6", real=True)
    q = np.array([0, 0, 0, 1, 0, 0, 0, q6], dtype=object)
    z = sp.Integer(0)
    v = np.array([S[n] for n in ("wx", "wy", "wz", "vx", "vy", "vz", "qd6")], dtype=object)
    f1 = [S[n] for n in ("n1x", "n1y", "n1z", "f1x", "f1y", "f1z")]
    f6 = [S[n] for n in ("n6x", "n6y", "n6z", "f6x", "f6y", "f6z")]
    v0, t0, g0 = np.array([z] * 7, dtype=object), np.array([z], dtype=object), [z] * 3
    parts = [dyn.aba(tree, q, v, np.array([S["tau6"]], dtype=object), np.array([z] * 12, dtype=object), g0),
             dyn.aba(tree, q, v0, t0, np.array(f1 + [z] * 6, dtype=object), g0),
             dyn.aba(tree, q, v0, t0, np.array([z] * 6 + f6, dtype=object), g0)]
    out = {}
    for (pre, qdd), vec in zip((("1c", "qdd_6c"), ("1ext", "qdd_61ext"), ("16ext", "qdd_6ext")), parts):
        for k, ax in enumerate("xyz"):
            out[f"alpha_{pre}_{ax}"], out[f"a_{pre}_{ax}"] = vec[k], vec[3 + k]
        out[qdd] = vec[6]
    trig = {sp.cos(q6): c6, sp.sin(q6): s6}
    res = {}
    for n, e in out.items():
        e = sp.sympify(e).xreplace(trig)
        e = e.xreplace({f: sp.nsimplify(f) for f in e.atoms(sp.Float)})
        res[n] = sp.cancel(sp.together(e))
    return res


def same_on_circle(a, b) -> bool:
    num = sp.numer(sp.together(sp.sympify(a) - sp.sympify(b)))
    num = sp.expand(num)
    if num == 0:
        return True
    return sp.rem(sp.Poly(num, s6), sp.Poly(s6 ** 2 + c6 ** 2 - 1, s6)).is_zero


def differs_numerically(a, b, seed=7, n=5) -> bool:
    """a != b shown at random points (a disproof needs no symbolic work)."""
    pts = numeric.random_points(n, seed)
    syms = sorted(set(sp.sympify(a).free_symbols | sp.sympify(b).free_symbols), key=str)
    fa, fb = sp.lambdify(syms, a, "numpy"), sp.lambdify(syms, b, "numpy")
    args = [pts[s.name] for s in syms]
    va, vb = np.broadcast_to(fa(*args), (n,)), np.broadcast_to(fb(*args), (n,))
    return bool(np.max(np.abs(va - vb)) > 1e-6 * (np.max(np.abs(vb)) + 1e-3))


@pytest.fixture(scope="module")
def result():
    return check.run_check()


@pytest.fixture(scope="module")
def model():
    return load_model(config.PAPER_MODEL)


@pytest.fixture(scope="module")
def derived(model):
    return aba_closed_forms(model)


@pytest.fixture(scope="module")
def verdicts(result):
    return {e["name"]: e for e in result["equations"]}


# --- schema and determinism ---------------------------------------------------------
def test_schema(result):
    assert list(result) == ["assumptions", "equations"]
    assert result["assumptions"] == config.ASSUMPTIONS and all(isinstance(a, str) and a for a in config.ASSUMPTIONS)
    assert [e["name"] for e in result["equations"]] == list(printed.PRINTED)
    assert len(result["equations"]) == 21
    for e in result["equations"]:
        assert list(e) == KEYS
        assert e["verdict"] in ("exact", "corrected", "not_reproduced")
        if e["verdict"] == "exact":
            assert e["correction"] is None and e["rel_error_after_correction"] is None
            assert e["rel_error_as_printed"] == 0.0
        elif e["verdict"] == "corrected":
            assert isinstance(e["correction"], str) and e["correction"]
            assert e["rel_error_as_printed"] > 1e-3 and e["rel_error_after_correction"] == 0.0
        else:
            assert e["correction"] is None and e["rel_error_after_correction"] is None
            assert e["rel_error_as_printed"] > 1e-3


def test_report_files_stable(result):
    files = report.report_files(load_model())
    assert set(files) == {"paper_check.json", "paper_check.md"}
    assert files["paper_check.json"] == json.dumps(result, indent=2, sort_keys=False) + "\n"
    assert report.report_files(None) == files
    md = files["paper_check.md"]
    for e in result["equations"]:
        assert f"`{e['name']}`" in md
    assert "unique best candidate." in md and "Warning" not in md


def test_print_table(tmp_path, result):
    buf = io.StringIO()
    with redirect_stdout(buf):
        report.print_table(tmp_path, saved_is_fresh=True)     # no files there: runs the check
    lines = buf.getvalue().splitlines()
    assert len(lines) == 2 + 21
    assert all(n in buf.getvalue() for n in printed.PRINTED)
    # fresh files are read instead
    files = report.report_files(None)
    for k, text in files.items():
        (tmp_path / k).write_text(text)
    assert report.saved_result(tmp_path) == result
    (tmp_path / "paper_check.json").write_text(files["paper_check.json"][:100])     # damaged
    assert report.saved_result(tmp_path) is None


def test_cli_check_paper():
    from ssmm.cli import main
    buf = io.StringIO()
    with redirect_stdout(buf):
        assert main(["check-paper"]) == 0
    assert "qdd_61ext" in buf.getvalue()


# --- the package's building blocks ------------------------------------------------------
def test_formula_parse_print_round_trip():
    """Every printed formula parses term by term, prints back to text that parses to the
    same tree, and evaluates to the printed expression; renaming renames every symbol."""
    P = printed.printed_expressions()
    for n, text in printed.PRINTED.items():
        tree = formula.parse_literal(text)
        assert formula.parse_literal(formula.sum_str(tree)) == tree, n
        assert sp.simplify(formula.evaluate(tree, S, exact=True) - P[n]) == 0, n
        names = formula.symbols_of(tree)
        assert names == {s.name for s in P[n].free_symbols}, n
        renamed = formula.rename(tree, {a: a + "_" for a in names})
        assert formula.symbols_of(renamed) == {a + "_" for a in names}, n
    with pytest.raises(ValueError, match="unknown symbol"):
        formula.parse_literal("m1 * zz")


def test_circle_algebra():
    """Reduction modulo c6^2 + s6^2 = 1, the zero test, and the exact block solve."""
    assert circle.reduce_circle(s6 ** 3) == sp.expand(s6 * (1 - c6 ** 2))
    assert circle.equal_on_circle(s6 ** 2 / (1 + c6), 1 - c6)
    assert not circle.equal_on_circle(s6, c6)
    m, k = sp.symbols("m k", positive=True)
    A = [[sp.sympify(e) for e in row] for row in ((m + s6 ** 2, m * c6, 0), (m * c6, m + k, 0), (0, 0, k))]
    B = [[sp.sympify(e) for e in row] for row in ((1, s6), (c6, 0), (m, 1))]     # A: blocks {0, 1}, {2}
    X = circle.solve_on_circle(A, B)
    for i in range(3):
        for j in range(2):
            assert circle.equal_on_circle(sum(A[i][r] * X[r][j] for r in range(3)), B[i][j]), (i, j)
    assert X[2][0] == m / k and X[0][1] != 0


def test_numeric_agrees_with_exact_derivation(model):
    """derive_numeric (ABA on floats) equals the exact closed forms at random points."""
    exact = closed_forms.derive_closed_forms(model)
    pts = numeric.random_points(4, 11)
    num = numeric.derive_numeric(model, pts)
    for n in config.NAMES:
        e = exact[n]
        syms = sorted(e.free_symbols, key=str)
        vals = np.broadcast_to(sp.lambdify(syms, e, "numpy")(*(pts[s.name] for s in syms)), (4,))
        assert numeric.rel_error(num[n], vals) < 1e-10, n
    assert numeric.rel_error([1.0, 2.0], np.array([1.0, 2.0])) == 0.0
    assert numeric.significant(0.123456789) == 0.123457 and numeric.significant(None) is None


def test_check_model_refuses_another_machine():
    with pytest.raises(ValueError, match="two bodies"):
        closed_forms.derive_closed_forms(load_model())        # the built-in CAT 262C


def test_search_finds_a_planted_misprint(model, derived, verdicts):
    """An exact formula with one coefficient changed is found and corrected with one edit;
    with no edits allowed there is no correction."""
    name = next(n for n, e in verdicts.items() if e["verdict"] == "exact")
    tree = formula.parse_literal(printed.PRINTED[name])
    path = next(p for p, s in edits.sums_in(tree) if len(s.terms) > 1)     # the first sum of several terms
    coef = edits.sum_at(tree, path).terms[0].coef
    planted = edits.apply_edits(tree, [edits.Edit(path, 0, "coef", (3 * coef,))])
    text = formula.sum_str(planted)
    assert differs_numerically(formula.evaluate(planted, S, exact=True), derived[name])
    scr = numeric.random_points(config.N_SCREEN, 5)
    target = numeric.derive_numeric(model, scr)[name]
    found = search.find_correction(text, derived[name], target, scr)
    assert found is not None
    mapping, fixes, root, fixed = found
    assert mapping == {} and len(fixes) == 1
    assert circle.equal_on_circle(formula.evaluate(fixed, S, exact=True), derived[name])
    words = search.correction_text(mapping, fixes, root)
    assert words == edits.describe(root, fixes[0]) and "term 1" in words
    assert search.find_correction(text, derived[name], target, scr, max_edits=0) is None


def test_candidate_edits_keep_the_printed_order():
    """Edits refer to terms as printed; applying one changes only its term."""
    tree = formula.parse_literal("2*m1*wx - m6*wz/Iy1 + (m1 + m6)*vx")
    cands = edits.candidate_edits(tree, ())
    assert {e.kind for e in cands} == {"coef", "drop", "replace", "insert"}
    drop = next(e for e in cands if e.kind == "drop" and e.term == 1)
    assert formula.sum_str(edits.apply_edits(tree, [drop])) == "2*m1*wx + (m1 + m6)*vx"
    inner = [p for p, _ in edits.sums_in(tree) if p]
    assert inner == [((2, 0),)] and formula.sum_str(edits.sum_at(tree, inner[0])) == "m1 + m6"
    assert "dropped" in edits.describe(tree, drop)


def test_name_parts_table_and_diagnosis(result, derived):
    """The 21 names map onto the split's parts as the paper names them; the table has a row
    per formula; a diagnosis is given only where its identities hold."""
    vc, e1, e6 = (np.arange(7) + 10 * k for k in range(3))
    parts = closed_forms.name_parts(vc, e1, e6)
    assert list(parts) == list(config.NAMES)
    assert (parts["alpha_1c_x"], parts["a_1c_z"], parts["qdd_6c"]) == (0, 5, 6)
    assert (parts["alpha_1ext_y"], parts["qdd_61ext"], parts["a_16ext_x"], parts["qdd_6ext"]) == (11, 16, 23, 26)
    lines = report.table_lines(result)
    assert len(lines) == 22 and lines[0].split()[:2] == ["name", "verdict"]
    assert all(e["name"] in line and e["verdict"] in line for e, line in zip(result["equations"], lines[1:]))
    literal = {n: formula.parse_literal(printed.PRINTED[n]) for n in diagnoses.DIAGNOSES}
    for n in diagnoses.DIAGNOSES:
        assert diagnoses.diagnosis(n, derived[n], literal[n])
        other = next(m for m in config.NAMES if m != n)
        assert diagnoses.diagnosis(n, derived[other], literal[n]) is None      # identities checked
    assert diagnoses.diagnosis("alpha_1c_x", derived["alpha_1c_x"], formula.parse_literal("m1")) is None


# --- the configuration ------------------------------------------------------------------
def test_configuration_loads(model):
    assert [b.name for b in model.bodies] == ["base", "arm"]
    assert {s.name for s in model.parameters} == PARAMETERS
    assert model.gravity == (0.0, 0.0, 0.0)
    base, arm = model.bodies
    assert arm.joint.kind == "revolute" and arm.joint.axis == 1 and arm.idealised
    assert all(sp.sympify(x) == 0 for x in arm.origin) and arm.rotation == ()
    assert sp.simplify(arm.com[0] - model.symbol("l6") / 2) == 0 and arm.com[1:] == (0, 0)
    I6 = np.array(arm.inertia, dtype=object).reshape(3, 3)
    assert I6[1, 1] == model.symbol("Iy6") and all(I6[i, j] == 0 for i in range(3) for j in range(3) if (i, j) != (1, 1))
    I1 = np.array(base.inertia, dtype=object).reshape(3, 3)
    assert [I1[i, i] for i in range(3)] == [model.symbol(n) for n in ("Ix1", "Iy1", "Iz1")]
    v = model.values()
    assert v["Ix1"] + v["Iy1"] >= v["Iz1"] and v["Ix1"] + v["Iz1"] >= v["Iy1"]


def test_convention_is_the_best(model):
    literal = {n: formula.parse_literal(printed.PRINTED[n]) for n in config.NAMES}
    rows = conventions.convention_scores(model, literal)
    mine = [n for _, n, m in rows if m]
    assert len(mine) == 1 and mine[0] == max(n for _, n, _ in rows)
    assert sorted(n for _, n, _ in rows)[-2] < mine[0]


# --- evidence for the assumptions, from the printed formulas alone ------------------------
def test_evidence_parameters_and_gravity():
    P = printed.printed_expressions()
    used = set().union(*(e.free_symbols for e in P.values()))
    state = {"c6", "s6", "wx", "wy", "wz", "vx", "vy", "vz", "qd6", "tau6"} | \
        {f"{k}{b}{a}" for k in "nf" for b in "16" for a in "xyz"}
    oddities = {"tau1", "c1", "s1", "l1", "w1", "qd1z"}
    assert {s.name for s in used} - state - oddities == PARAMETERS


def test_evidence_denominators():
    P = printed.printed_expressions()
    m1, m6, l6, Ix1, Iz1, Iy6 = (S[n] for n in ("m1", "m6", "l6", "Ix1", "Iz1", "Iy6"))
    M, D = m1 + m6, 4 * Iy6 * (m1 + m6) + m1 * m6 * l6 ** 2
    Da = 4 * Ix1 * Iz1 * M + m1 * m6 * l6 ** 2 * (Ix1 * c6 ** 2 + Iz1 * s6 ** 2)
    den = lambda n: sp.denom(sp.together(P[n]))  # noqa: E731
    assert same_on_circle(den("alpha_1ext_x"), Da)
    assert same_on_circle(den("a_1ext_x"), M * D)
    assert same_on_circle(den("qdd_6ext"), D)


def test_evidence_arm_forces_rotate_into_base():
    """With n6y = 0, the arm-force formulas are the base-force ones with f1 = R f6, n1 = R n6."""
    P = printed.printed_expressions()
    R = sp.Matrix([[c6, 0, s6], [0, 1, 0], [-s6, 0, c6]])
    f1 = R * sp.Matrix([S["f6x"], S["f6y"], S["f6z"]])
    n1 = R * sp.Matrix([S["n6x"], S["n6y"], S["n6z"]])
    sub = dict(zip((S[k] for k in ("n1x", "n1y", "n1z", "f1x", "f1y", "f1z")), list(n1) + list(f1)))
    for q in ("alpha_{}_x", "alpha_{}_y", "alpha_{}_z", "a_{}_x", "a_{}_y", "a_{}_z"):
        a = P[q.format("16ext")].subs(S["n6y"], 0)
        b = P[q.format("1ext")].xreplace(sub).subs(S["n6y"], 0)
        assert same_on_circle(a, b), q


# --- the verdicts, re-verified ----------------------------------------------------------------
def test_check_derivation_matches_aba(model, derived):
    ours = closed_forms.derive_closed_forms(model)
    for n in config.NAMES:
        assert same_on_circle(ours[n], derived[n]), n


def test_exact_verdicts(verdicts, derived):
    P = printed.printed_expressions()
    exact = [n for n, e in verdicts.items() if e["verdict"] == "exact"]
    assert len(exact) >= 15
    for n in exact:
        assert same_on_circle(P[n], derived[n]), n


def test_corrected_verdicts(verdicts, derived):
    P = printed.printed_expressions()
    fixes = check.corrections()
    corrected = [n for n, e in verdicts.items() if e["verdict"] == "corrected"]
    assert sorted(fixes) == sorted(corrected)
    for n in corrected:
        mapping, edits = fixes[n]
        assert len(edits) <= search.MAX_EDITS
        assert set(mapping) == set(search.NOTATION) & {s.name for s in P[n].free_symbols}
        fixed = check.apply_correction(n, mapping, edits)
        assert same_on_circle(fixed, derived[n]), n
        # the correction is needed: the printed formula is not the derived one
        assert differs_numerically(P[n], derived[n]), n
        # and so are its edits: the notation fixes alone do not suffice
        if edits:
            notated = P[n].xreplace({S[a]: S[b] for a, b in mapping.items()})
            assert differs_numerically(notated, derived[n]), n
        # the text names every fix
        for a, b in mapping.items():
            assert f"{a} -> {b} (notation)" in verdicts[n]["correction"]


def test_not_reproduced(verdicts, derived):
    P = printed.printed_expressions()
    for n, e in verdicts.items():
        if e["verdict"] == "not_reproduced":
            assert differs_numerically(P[n], derived[n]), n
            mapping = next(search.notation_choices(formula.parse_literal(printed.PRINTED[n])))
            notated = P[n].xreplace({S[a]: S[b] for a, b in mapping.items()})
            assert differs_numerically(notated, derived[n]), n


# --- the derivation is the general one, not tuned to the paper ---------------------------------
def _variant(tmp_path, replace):
    text = config.PAPER_MODEL.read_text()
    for old, new in replace:
        assert old in text
        text = text.replace(old, new)
    p = tmp_path / "variant.toml"
    p.write_text(text)
    return load_model(p)


def test_not_tuned_arm_roll_inertia(tmp_path):
    """With Ix6 != 0 the derived alpha_1c_x is no longer the printed one."""
    m = _variant(tmp_path, [("Iy6 = 940.30875", "Iy6 = 940.30875\nIx6 = 10.0"),
                            ("inertia = { ixx = 0, iyy = \"Iy6\", izz = 0 }",
                             "inertia = { ixx = \"Ix6\", iyy = \"Iy6\", izz = 0 }")])
    d = closed_forms.derive_closed_forms(m)
    Ix6 = m.symbol("Ix6")
    assert Ix6 in d["alpha_1c_x"].free_symbols
    P = printed.printed_expressions()
    assert differs_numerically(P["alpha_1c_x"], d["alpha_1c_x"].xreplace({Ix6: sp.Rational(3, 10)}))
    assert same_on_circle(d["alpha_1c_x"].xreplace({Ix6: 0}), P["alpha_1c_x"])


def test_not_tuned_joint_offset(tmp_path):
    """With the joint away from the base's centre of mass, alpha_1ext_y != n1y/Iy1."""
    m = _variant(tmp_path, [("l6 = 3.3 ", "l6 = 3.3\nh = -1.2 "), ("origin = [0, 0, 0]", "origin = [\"h\", 0, 0]")])
    d = closed_forms.derive_closed_forms(m)
    P = printed.printed_expressions()
    assert m.symbol("h") in d["alpha_1ext_y"].free_symbols
    assert differs_numerically(P["alpha_1ext_y"], d["alpha_1ext_y"].xreplace({m.symbol("h"): sp.Rational(-6, 5)}))


def test_not_reproduced_diagnosis_is_verified(verdicts):
    md = report.report_files(None)["paper_check.md"]
    for n in diagnoses.DIAGNOSES:
        if verdicts[n]["verdict"] == "not_reproduced":
            section = md[md.index(f"### `{n}`"):]
            assert "Diagnosis (verified symbolically)" in section.split("###")[1]
