"""The check against the paper: derive the paper's 21 closed forms with the general
code and compare them with the printed ones (derive/paper/printed.py).  This module
runs the check; each step has its own module:

1. config.py: the printed formulas describe a simplified machine; its assumptions,
   read off the formulas (ASSUMPTIONS), are a configuration of the general model,
   models/paper_closed_forms.toml.  conventions.py: the arm-angle convention is
   chosen by trying every candidate (``convention_scores``).
2. closed_forms.py: ``derive_closed_forms`` runs the general derivation on that
   configuration (CRBA and RNEA, solved exactly on c6² + s6² = 1 by circle.py),
   split as the generated ``forward_dynamics_split`` splits vdot.  numeric.py:
   ``derive_numeric`` evaluates the same split with ``dynamics.aba`` on floats;
   the two must agree.
3. Each printed formula (parsed term by term by formula.py) is compared with its
   derivation: exact symbolic equality on the circle (``equal_on_circle``), and the
   RMS relative error over random points.
4. search.py: where they differ, ``find_correction`` searches the smallest edit of
   the printed text (edits.py) that makes it exact: first the notation fixes, then
   up to MAX_EDITS edits.  diagnoses.py: what a formula no correction reproduces
   is instead, when verified.  Nothing is ever fitted: the derivation does not know
   the printed formulas, and a correction counts only when it makes the printed
   formula *identical* to the derivation.
5. report.py: the JSON and Markdown reports in generated/ and the verdict table.

API: run_check(), corrections(), apply_correction(name, mapping, edits).
"""
from __future__ import annotations

import functools
import hashlib
import json

import numpy as np
import sympy as sp

from ..model import ROOT
from .circle import equal_on_circle
from .closed_forms import derive_closed_forms
from .config import (ASSUMPTIONS, N_POINTS, N_SCREEN, NAMES, PAPER_MODEL, S, SEED_POINTS,
                     SEED_SCREEN, paper_model)
from .conventions import convention_scores
from .diagnoses import diagnosis
from .edits import apply_edits
from .formula import evaluate, parse_literal, rename, sum_str
from .numeric import derive_numeric, random_points, rel_error, significant
from .printed import PRINTED
from .search import correction_text, find_correction, notation_choices


def _input_hash() -> str:
    """Digest of the sources the check depends on: the cache key of a run in this process."""
    h = hashlib.sha256()
    files = sorted((ROOT / "derive").rglob("*.py")) + [PAPER_MODEL]
    for f in files:
        h.update(f.relative_to(ROOT).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


@functools.lru_cache(maxsize=2)
def _run(digest: str) -> dict:
    model = paper_model()
    derived = derive_closed_forms(model)
    literal = {n: parse_literal(PRINTED[n]) for n in NAMES}
    pts, scr = random_points(N_POINTS, SEED_POINTS), random_points(N_SCREEN, SEED_SCREEN)
    num, num_scr = derive_numeric(model, pts), derive_numeric(model, scr)
    equations, details = [], {}
    for n in NAMES:
        expr = evaluate(literal[n], S, exact=True)
        err_printed = rel_error(evaluate(literal[n], pts) * np.ones(N_POINTS), num[n])
        info = {"derived": derived[n]}
        if equal_on_circle(expr, derived[n]):
            _assert_small(n, err_printed)
            verdict, corr, e0, e1 = "exact", None, 0.0, None
        else:
            found = find_correction(PRINTED[n], derived[n], num_scr[n], scr)
            if found:
                mapping, edits, root, fixed = found
                _assert_small(n, rel_error(evaluate(fixed, pts) * np.ones(N_POINTS), num[n]))
                verdict, corr, e0, e1 = "corrected", correction_text(mapping, edits, root, literal[n]), \
                    err_printed, 0.0
                info.update(mapping=mapping, edits=edits, corrected=sum_str(fixed))
            else:
                verdict, corr, e0, e1 = "not_reproduced", None, err_printed, None
                info["diagnosis"] = diagnosis(n, derived[n], literal[n])
            mapping = next(notation_choices(literal[n]))
            if mapping:
                notated = rename(literal[n], mapping)
                info["notation_only"] = (mapping, rel_error(evaluate(notated, pts) * np.ones(N_POINTS), num[n]))
        equations.append({"name": n, "verdict": verdict, "correction": corr,
                          "rel_error_as_printed": significant(e0), "rel_error_after_correction": significant(e1)})
        details[n] = info
    result = {"assumptions": list(ASSUMPTIONS), "equations": equations}
    return {"result": result, "details": details, "conventions": convention_scores(model, literal)}


def full_run() -> dict:
    """{"result": the verdicts (run_check), "details": per formula the derivation, correction and
    notes, "conventions": convention_scores rows}: what the report is written from.  Computed
    once per state of the sources in a process."""
    return _run(_input_hash())


def corrections() -> dict:
    """name -> (notation mapping, edits) for every corrected equation; apply with
    ``apply_correction``."""
    det = full_run()["details"]
    return {n: (dict(d["mapping"]), tuple(d["edits"])) for n, d in det.items() if "edits" in d}


def apply_correction(name: str, mapping: dict, edits) -> sp.Expr:
    """The printed formula `name` with a correction applied, as a sympy expression."""
    root = rename(parse_literal(PRINTED[name]), mapping)
    return evaluate(apply_edits(root, edits), S, exact=True)


def _assert_small(name, err):
    if not err < 1e-9:
        raise AssertionError(f"{name}: symbolically exact but numeric error {err:g}: "
                             "the symbolic and numeric derivations disagree")


def run_check() -> dict:
    """{"assumptions": [...], "equations": [{name, verdict, correction,
    rel_error_as_printed, rel_error_after_correction}, ...]} in the paper's order."""
    return json.loads(json.dumps(full_run()["result"]))
