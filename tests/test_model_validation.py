"""The model file: the built-in CAT 262C loads as documented, and every bad variant
is refused with a one-line ModelError naming the key (and by the CLI with exit 2)."""
from __future__ import annotations

import math
import tomllib
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import sympy as sp

from derive.model import BUILTIN_MODELS, DEFAULT_MODEL, ModelError, build_tree, load_model
from ssmm.cli import main

SRC = DEFAULT_MODEL.read_text()


def variant(tmp_path, *edits, name="bad.toml"):
    """The built-in file with text edits (old, new[, count]); each old must occur."""
    text = SRC
    for old, new, *count in edits:
        assert old in text, old
        text = text.replace(old, new, *count)
    path = tmp_path / name
    path.write_text(text)
    return path


# (id, edits, a key path the message must contain)
BAD = [
    ("missing_mass", [('mass = "m1"\n', "")], "body[0] (base).mass:"),
    ("unknown_key", [('mass = "m1"', 'mas = "m1"')], "body[0] (base).mas:"),
    ("unknown_top_key", [('name = "cat262c"', 'name = "cat262c"\ncolour = "yellow"')], "colour:"),
    ("negative_mass_parameter", [("m1 = 2389.0", "m1 = -2389.0")], "body[0] (base).mass:"),
    ("zero_mass", [('mass = "m1"', "mass = 0")], "body[0] (base).mass:"),
    ("zero_box_dimension", [('inertia = { box = ["a", "b", "c"] }', 'inertia = { box = ["a", 0, "c"] }')],
     "body[0] (base).inertia.box[1]:"),
    ("negative_box_dimension", [('inertia = { box = ["a", "b", "c"] }', 'inertia = { box = ["a", "b", -1.2] }')],
     "body[0] (base).inertia.box[2]:"),
    ("negative_length_parameter", [("a = 3.0 ", "a = -3.0 ")], "body[0] (base).inertia.box[0]:"),
    ("negative_wheel_radius", [("r = 0.45", "r = -0.45")], "body[1] (wheel_fl).inertia.cylinder[0]:"),
    ("zero_arm_length", [("l6 = 3.3", "l6 = 0")], "body[5] (arm).inertia.rod[1]:"),
    ("nan_parameter", [("m1 = 2389.0", "m1 = nan")], "parameters.m1:"),
    ("nan_mass", [('mass = "m1"', "mass = nan")], "body[0] (base).mass:"),
    ("nan_origin", [('origin = ["f", "e", "-d"]', 'origin = ["f", nan, "-d"]')], "body[1] (wheel_fl).origin[1]:"),
    ("inf_stiffness", [("stiffness = 6.89e9", "stiffness = inf")], "contact.stiffness:"),
    ("inertia_not_positive_definite",
     [('inertia = { box = ["a", "b", "c"] }', "inertia = { ixx = 1, iyy = 1, izz = 1, ixy = 2 }")],
     "body[0] (base).inertia:"),
    ("inertia_not_positive_definite_even_idealised",
     [('inertia = { box = ["a", "b", "c"] }', "inertia = { ixx = 1, iyy = 1, izz = 1, ixy = 2 }"),
      ('mass = "m1"', 'mass = "m1"\nidealised = true')],
     "body[0] (base).inertia:"),
    ("inertia_triangle_inequality",
     [('inertia = { box = ["a", "b", "c"] }', "inertia = { ixx = 1, iyy = 1, izz = 5 }")],
     "body[0] (base).inertia:"),
    ("unknown_parent", [('parent = "base"', 'parent = "bsae"', 1)], "body[1] (wheel_fl).parent:"),
    ("duplicate_body", [('name = "wheel_fr"', 'name = "wheel_fl"')], "body[2] (wheel_fl).name:"),
    ("duplicate_of_disabled_body", [('name = "bucket"', 'name = "arm"')], "body[6] (arm).name:"),
    ("unknown_parameter", [('origin = ["f", "e", "-d"]', 'origin = ["f", "e", "-dd"]')],
     "body[1] (wheel_fl).origin[2]:"),
    # names SymPy knows but the model does not: Euler's E, the imaginary unit, builtins
    ("sympy_constant_E", [('origin = ["f", "e", "-d"]', 'origin = ["f", "E", "-d"]')],
     "body[1] (wheel_fl).origin[1]:"),
    ("imaginary_unit", [('origin = ["f", "e", "-d"]', 'origin = ["f", "e", "-d*I"]')],
     "body[1] (wheel_fl).origin[2]:"),
    ("python_builtin", [('origin = ["f", "e", "-d"]', "origin = [\"f\", \"e\", \"__import__('os').getpid()\"]")],
     "body[1] (wheel_fl).origin[2]:"),
    ("not_real", [('origin = ["f", "e", "-d"]', 'origin = ["f", "e", "sqrt(-d)"]')],
     "body[1] (wheel_fl).origin[2]:"),
    ("not_arithmetic", [('origin = ["f", "e", "-d"]', 'origin = ["f", "e", "d > 0"]')],
     "body[1] (wheel_fl).origin[2]:"),
    ("unparsable", [('origin = ["f", "e", "-d"]', 'origin = ["f", "e", "d**"]')],
     "body[1] (wheel_fl).origin[2]:"),
    ("bad_axis", [('axis = "y"', 'axis = "w"', 1)], "body[1] (wheel_fl).axis:"),
    ("bad_joint", [('joint = "revolute"', 'joint = "spherical"', 1)], "body[1] (wheel_fl).joint:"),
    ("second_free_joint", [('joint = "revolute"', 'joint = "free"', 1)], "body[1] (wheel_fl).joint:"),
    ("gravity_length", [("vector = [0.0, 0.0, -9.81]", "vector = [0.0, -9.81]")], "gravity.vector:"),
    ("wheel_points", [("wheel_points = 32", "wheel_points = 2")], "contact.wheel_points:"),
    ("not_toml", [("[gravity]", "[gravity")], "not valid TOML"),
]


@pytest.mark.parametrize("edits, key", [b[1:] for b in BAD], ids=[b[0] for b in BAD])
def test_bad_model_is_refused(tmp_path, capsys, edits, key):
    path = variant(tmp_path, *edits)
    with pytest.raises(ModelError) as exc:
        load_model(path)
    msg = str(exc.value)
    assert "\n" not in msg and msg.strip() == msg, msg
    assert msg.startswith(f"{path}: "), msg
    assert key in msg, msg

    out = tmp_path / "out" / "model.urdf"
    assert main(["urdf", "--model", str(path), "--out", str(out)]) == 2
    assert not out.exists() and not out.parent.exists()
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("ssmm: error: ") and key in err, err


def test_cli_writes_urdf_for_a_good_model(tmp_path):
    out = tmp_path / "out" / "model.urdf"
    assert main(["urdf", "--model", str(DEFAULT_MODEL), "--out", str(out)]) == 0
    root = ET.parse(out).getroot()
    assert len(root.findall("link")) == 6 and len(root.findall("joint")) == 5
    assert sorted(p.name for p in out.parent.iterdir()) == ["model.urdf"]   # no temp files left


def test_triangle_inequality_accepted_when_idealised(tmp_path):
    inertia = ('inertia = { box = ["a", "b", "c"] }', "inertia = { ixx = 1, iyy = 1, izz = 5 }")
    path = variant(tmp_path, inertia, ('mass = "m1"', 'mass = "m1"\nidealised = true'))
    model = load_model(path)
    assert model.bodies[0].idealised
    assert np.array_equal(np.array([float(x) for x in model.bodies[0].inertia]).reshape(3, 3),
                          np.diag([1.0, 1.0, 5.0]))
    assert np.allclose(build_tree(model).I[0][:3, :3], np.diag([1.0, 1.0, 5.0]))
    out = tmp_path / "ok.urdf"
    assert main(["urdf", "--model", str(path), "--out", str(out)]) == 0 and out.exists()


def test_explicit_inertia_with_products(tmp_path):
    """A valid full inertia table is taken as written (about the com, body frame)."""
    path = variant(tmp_path, ('inertia = { box = ["a", "b", "c"] }',
                              'inertia = { ixx = 800, iyy = 2000, izz = "2100", ixy = -30, iyz = 5 }'))
    I = np.array([float(x) for x in load_model(path).bodies[0].inertia]).reshape(3, 3)
    assert np.array_equal(I, [[800, -30, 0], [-30, 2000, 5], [0, 5, 2100]])


def test_paper_model_is_the_builtin_machine_with_the_papers_contact():
    """models/cat262c_paper.toml: the same machine (every parameter, body and gravity),
    only the contact is the paper's: 32 points on each rim, K = 6.89e9, D = 1e3."""
    paper, user = load_model(BUILTIN_MODELS / "cat262c_paper.toml"), load_model()
    assert paper.name == "cat262c_paper"
    assert paper.values() == user.values() and paper.gravity == user.gravity
    assert [(b.name, b.parent, b.mass, b.inertia, b.com) for b in paper.bodies] == \
        [(b.name, b.parent, b.mass, b.inertia, b.com) for b in user.bodies]
    c = paper.contact
    assert (c.stiffness, c.damping, c.friction, c.wheel_points, c.wheel_contact) == \
        (6.89e9, 1.0e3, 0.8, 32, "points")
    tree = build_tree(paper)
    assert sum(len(p) for p in tree.contact_points) == 8 + 32 * 4 + 1 == 137 and not any(tree.rims)


# --- the valid built-in file ------------------------------------------------------
P = tomllib.loads(SRC)["parameters"]


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_builtin_model_shape(model):
    assert model.name == "cat262c"
    assert [b.name for b in model.bodies] == ["base", "wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr", "arm"]
    assert (model.nq, model.nv) == (12, 11)
    assert [b.parent for b in model.bodies] == [-1, 0, 0, 0, 0, 0]
    assert [b.joint.kind for b in model.bodies] == ["free"] + ["revolute"] * 5
    assert all(b.joint.axis == 1 for b in model.bodies[1:])
    # round tyres: one moving point per wheel; 8 base corners, the bucket tip
    assert model.contact.wheel_contact == "rim" and model.contact.damping == 1.0e7
    tree = build_tree(model)
    assert sum(len(p) for p in tree.contact_points) + sum(r is not None for r in tree.rims) == 8 + 4 + 1
    assert model.gravity == (0.0, 0.0, -9.81)
    assert model.values() == {k: float(v) for k, v in P.items()}


def closed_forms():
    a, b, c, r, w, eps, l6 = (P[k] for k in ("a", "b", "c", "r", "w", "eps", "l6"))
    m1, mw, m6 = P["m1"], P["mw"], P["m6"]
    box = np.diag([m1 * (b**2 + c**2) / 12, m1 * (a**2 + c**2) / 12, m1 * (a**2 + b**2) / 12])
    radial = mw * (3 * r**2 + w**2) / 12
    wheel = np.diag([radial, mw * r**2 / 2, radial])
    arm = np.diag([m6 * 2 * eps**2 / 12, m6 * (l6**2 + eps**2) / 12, m6 * (l6**2 + eps**2) / 12])
    return [(m1, (0, 0, 0), box)] + [(mw, (0, 0, 0), wheel)] * 4 + [(m6, (l6 / 2, 0, 0), arm)]


def test_inertias_are_the_closed_forms(model):
    tree = build_tree(model)
    for i, (m, com, Ic) in enumerate(closed_forms()):
        body = model.bodies[i]
        num = np.array([float(x.xreplace(model.parameters)) for x in body.inertia]).reshape(3, 3)
        assert np.allclose(num, Ic, rtol=1e-14, atol=0), body.name
        assert float(body.mass.xreplace(model.parameters)) == m
        # the spatial inertia about the body origin (parallel-axis theorem)
        c = np.array(com, dtype=float)
        I = tree.I[i]
        assert np.allclose(I[:3, :3], Ic + m * (c @ c * np.eye(3) - np.outer(c, c)), rtol=1e-14, atol=1e-9)
        assert np.allclose(I[3:, 3:], m * np.eye(3), rtol=1e-14, atol=0)
        assert np.allclose(I[:3, 3:], m * np.array([[0, -c[2], c[1]], [c[2], 0, -c[0]], [-c[1], c[0], 0]]),
                           rtol=1e-14, atol=0)
        assert np.allclose(I, I.T, rtol=0, atol=1e-9)
    # symbolically as well: the expressions are the closed forms in the parameters
    s = {k: model.symbol(k) for k in P}
    base = model.bodies[0].inertia
    assert sp.simplify(base[0] - s["m1"] * (s["b"] ** 2 + s["c"] ** 2) / 12) == 0
    assert sp.simplify(model.bodies[1].inertia[4] - s["mw"] * s["r"] ** 2 / 2) == 0
    assert sp.simplify(model.bodies[5].inertia[8] - s["m6"] * (s["l6"] ** 2 + s["eps"] ** 2) / 12) == 0


def test_joint_frames_and_contact_points(model):
    tree = build_tree(model)
    f, e, d, h, z = P["f"], P["e"], P["d"], P["h"], P["arm_pivot_z"]
    origins = [(f, e, -d), (f, -e, -d), (-f, e, -d), (-f, -e, -d), (h, 0, z)]
    for i, o in enumerate(origins, start=1):
        X = tree.Xtree[i]
        assert np.allclose(X[:3, :3], np.eye(3))
        assert np.allclose(X[3:, :3], -np.array([[0, -o[2], o[1]], [o[2], 0, -o[0]], [-o[1], o[0], 0]]))
    pts = lambda i: [tuple(float(sp.sympify(x).xreplace(model.parameters)) for x in p) for p in model.bodies[i].contact_points]
    a, b, c = P["a"], P["b"], P["c"]
    assert sorted(pts(0)) == sorted((sx * a / 2, sy * b / 2, sz * c / 2)
                                    for sx in (1, -1) for sy in (1, -1) for sz in (1, -1))
    for i in range(1, 5):
        rim = np.array(pts(i))
        assert rim.shape == (32, 3) and len({tuple(np.round(p, 12)) for p in rim}) == 32
        assert np.allclose(np.hypot(rim[:, 0], rim[:, 2]), P["r"]) and np.allclose(rim[:, 1], 0)
        assert np.allclose(sorted(np.arctan2(-rim[:, 2], rim[:, 0]) % (2 * math.pi)),
                           2 * math.pi * np.arange(32) / 32)
    assert pts(5) == [(P["l6"], 0.0, 0.0)]


def test_contact_table_is_optional(tmp_path):
    """Without [contact] a model gets the paper's law (K = 6.89e9, D = 1e3) and mu = 0.8,
    32 points per wheel — the contact of models/cat262c_paper.toml."""
    import re
    m = re.search(r"\n\[contact\]\n(?:[^\[\n][^\n]*\n|\n)*", SRC)
    assert m and "stiffness" in m.group(0)
    path = tmp_path / "nocontact.toml"
    path.write_text(SRC.replace(m.group(0), "\n"))
    got, ref = load_model(path).contact, load_model(BUILTIN_MODELS / "cat262c_paper.toml").contact
    assert got == ref


def test_contact_keys_default_one_by_one_and_overrides_add_the_table(tmp_path):
    """A partial [contact] takes the defaults for the keys it leaves out; a model variant
    with a contact override works on a file without [contact] (the table is added)."""
    import re
    from ssmm.sim.variants import apply_overrides
    m = re.search(r"\n\[contact\]\n(?:[^\[\n][^\n]*\n|\n)*", SRC)
    partial = tmp_path / "partial.toml"
    partial.write_text(SRC.replace(m.group(0), '\n[contact]\nwheel_contact = "rim"\n\n'))
    c = load_model(partial).contact
    assert (c.stiffness, c.damping, c.friction, c.wheel_contact) == (6.89e9, 1e3, 0.8, "rim")
    bare = tmp_path / "bare.toml"
    bare.write_text(apply_overrides(SRC.replace(m.group(0), "\n"), {"contact": {"damping": 1e7}}))
    assert load_model(bare).contact.damping == 1e7
