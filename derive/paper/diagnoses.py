"""Diagnoses of printed formulas that no small correction reproduces: a statement of
what the printed formula is instead, shown in the report only when both of its
identities (one for the derivation, one for the printed text after its notation
fixes) hold symbolically on the circle.
"""
from __future__ import annotations

from .circle import equal_on_circle
from .config import C6, S, S6
from .formula import Sum, evaluate, rename
from .search import notation_choices


def _qdd_6c_form(M, k):
    """q̈6c written with the total mass M and k times the base's reaction tau6/Iy1."""
    m1, m6, l6, Ix1, Iy1, Iz1, Iy6, wx, wz, tau6 = (
        S[n] for n in ("m1", "m6", "l6", "Ix1", "Iy1", "Iz1", "Iy6", "wx", "wz", "tau6"))
    D = 4 * Iy6 * M + m1 * m6 * l6 ** 2
    vel = (Ix1 - Iz1) * wx * wz * D + Iy1 * l6 ** 2 * m1 * m6 * (
        (C6 ** 2 - S6 ** 2) * wx * wz + C6 * S6 * (wx ** 2 - wz ** 2))
    return (vel + tau6 * (4 * Iy1 * M + k * D)) / (Iy1 * D)


# name -> (statement, [(expression the derivation must equal, expression the printed formula
# after its notation fixes must equal)]): shown only when every identity holds symbolically
DIAGNOSES = {
    "qdd_6c": ("The printed formula (after the notation fixes) is the derived one with the total "
               "mass m1 + m6 replaced by m1 + 2 m6 wherever it enters and the base's reaction term "
               "tau6/Iy1 doubled: derived = F(m1 + m6, 1), printed = F(m1 + 2 m6, 2) with F(M, k) "
               "= ((Ix1 - Iz1) wx wz D + Iy1 l6^2 m1 m6 ((c6^2 - s6^2) wx wz + c6 s6 (wx^2 - wz^2)) "
               "+ tau6 (4 Iy1 M + k D)) / (Iy1 D), D = 4 Iy6 M + m1 m6 l6^2. A systematic error, "
               "not a misprint.",
               lambda: (_qdd_6c_form(S["m1"] + S["m6"], 1), _qdd_6c_form(S["m1"] + 2 * S["m6"], 2))),
}


def diagnosis(name, derived, literal: Sum) -> str | None:
    """The verified statement for formula `name` (derivation `derived`, printed `literal`), or None."""
    if name not in DIAGNOSES:
        return None
    text, build = DIAGNOSES[name]
    want_derived, want_printed = build()
    notated = evaluate(rename(literal, next(notation_choices(literal))), S, exact=True)
    ok = equal_on_circle(derived, want_derived) and equal_on_circle(notated, want_printed)
    return text if ok else None
