"""The arm-angle convention: every candidate (arm along +-x1 or +-z1 at q6 = 0,
rotation about +y1 or -y1) derived with the general numeric code and scored by how
many printed formulas it makes exact; the model file must use the unique best.
"""
from __future__ import annotations

import dataclasses

import numpy as np
import sympy as sp

from ..model import Model
from .config import NAMES, SEED_CONVENTION
from .formula import evaluate
from .numeric import derive_numeric, random_points, rel_error

CONVENTIONS = (
    # (label, fixed rotation of the arm's joint frame, com)
    ("arm along +x1 at q6 = 0, rotation about +y1", (), ("l6/2", 0, 0)),
    ("arm along -x1 at q6 = 0, rotation about +y1", (), ("-l6/2", 0, 0)),
    ("arm along +z1 at q6 = 0, rotation about +y1", (), (0, 0, "l6/2")),
    ("arm along -z1 at q6 = 0, rotation about +y1", (), (0, 0, "-l6/2")),
    ("arm along +x1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), ("l6/2", 0, 0)),
    ("arm along -x1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), ("-l6/2", 0, 0)),
    ("arm along +z1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), (0, 0, "-l6/2")),
    ("arm along -z1 at q6 = 0, rotation about -y1 (frame turned about x1)", ((0, "pi"),), (0, 0, "l6/2")),
    ("arm along -x1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), ("l6/2", 0, 0)),
    ("arm along +x1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), ("-l6/2", 0, 0)),
    ("arm along +z1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), (0, 0, "l6/2")),
    ("arm along -z1 at q6 = 0, rotation about -y1 (frame turned about z1)", ((2, "pi"),), (0, 0, "-l6/2")),
)


def _variant(model: Model, rotation, com) -> Model:
    ex = lambda x: sp.sympify(x, locals={"l6": model.symbol("l6")})  # noqa: E731
    arm = model.bodies[1]
    arm = dataclasses.replace(arm, rotation=tuple((ax, ex(a)) for ax, a in rotation),
                              com=tuple(ex(c) for c in com))
    return dataclasses.replace(model, bodies=(model.bodies[0], arm))


def _matches_file(model: Model, rotation, com) -> bool:
    arm = _variant(model, rotation, com).bodies[1]
    return arm.rotation == model.bodies[1].rotation and tuple(map(sp.sympify, arm.com)) == \
        tuple(map(sp.sympify, model.bodies[1].com))


def convention_scores(model: Model, literal: dict) -> list:
    """(label, number of printed formulas exact at random points, is the file's) per candidate."""
    pts = random_points(3, SEED_CONVENTION)
    rows = []
    for label, rot, com in CONVENTIONS:
        vals = derive_numeric(_variant(model, rot, com), pts)
        n = sum(rel_error(evaluate(literal[k], pts) * np.ones(3), vals[k]) < 1e-9 for k in NAMES)
        rows.append((label, n, _matches_file(model, rot, com)))
    return rows
