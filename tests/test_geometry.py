"""Visual and collision geometry: derived from the model file's dimensions (or a mesh it
names), written into the URDF, loaded by Pinocchio (its geometry models) and MuJoCo."""
from __future__ import annotations

import re
import struct

import numpy as np
import pytest

from derive import geometry
from derive.model import DEFAULT_MODEL, ModelError, build_tree, load_model
from derive.urdf import to_urdf
from ssmm.cli import main

pin = pytest.importorskip("pinocchio")
mujoco = pytest.importorskip("mujoco")

MODEL_TEXT = DEFAULT_MODEL.read_text()
ARM_INERTIA = 'inertia = { rod = ["eps", "l6"] }\n'
ARM_GEOMETRY = re.compile(r"^geometry = \[\n(?:    .*\n)*\]\n", re.M)     # the built-in arm's drawn shapes


def _variant(tmp_path, arm_geometry: str, name="variant.toml"):
    """The built-in model with the arm's geometry entry replaced (or removed: "")."""
    assert MODEL_TEXT.count(ARM_INERTIA) == 1 and len(ARM_GEOMETRY.findall(MODEL_TEXT)) == 1
    p = tmp_path / name
    p.write_text(ARM_GEOMETRY.sub("", MODEL_TEXT).replace(ARM_INERTIA, ARM_INERTIA + arm_geometry + "\n"))
    return p


def _tetra_stl(path, size=0.5):
    """Binary STL of a tetrahedron with edges `size` along x, y, z from the origin."""
    v = np.array([[0, 0, 0], [size, 0, 0], [0, size, 0], [0, 0, size]], dtype=np.float32)
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    out = bytearray(b"ssmm test tetrahedron".ljust(80, b" ")) + struct.pack("<I", len(faces))
    for f in faces:
        a, b, c = v[list(f)]
        n = np.cross(b - a, c - a)
        out += struct.pack("<12fH", *(n / np.linalg.norm(n)), *a, *b, *c, 0)
    path.write_bytes(bytes(out))
    return path


def _urdf(tmp_path, model, name="m.urdf"):
    p = tmp_path / name
    p.write_text(to_urdf(model, mesh_base=tmp_path))
    return p


def test_default_shapes_are_the_solids_of_the_inertias(tmp_path):
    model = load_model(_variant(tmp_path, ""))           # the arm without its drawn shapes
    v = model.values()
    shapes = {b.name: s for b, s in zip(model.bodies, geometry.numeric(model))}
    assert shapes["base"][0]["kind"] == "box"
    assert shapes["base"][0]["size"] == [v["a"], v["b"], v["c"]]
    for w in ("wheel_fl", "wheel_fr", "wheel_rl", "wheel_rr"):
        (s,) = shapes[w]
        assert s["kind"] == "cylinder" and s["size"] == [v["r"], v["w"]]
        np.testing.assert_allclose(s["R"][:, 2], [0, -1, 0], atol=1e-15)     # the cylinder's axis: the wheel axle y
    (arm,) = shapes["arm"]
    assert arm["kind"] == "box" and arm["size"] == [v["l6"], v["eps"], v["eps"]]
    assert arm["xyz"] == [v["l6"] / 2, 0.0, 0.0]                            # centred on the arm's com


def test_the_built_in_arm_is_drawn_as_two_lift_arms_and_a_bucket():
    model = load_model()
    v = model.values()
    arm = geometry.numeric(model)[[b.name for b in model.bodies].index("arm")]
    assert [s["kind"] for s in arm] == ["box"] * 3
    assert [s["xyz"][1] for s in arm] == [v["b"] / 2 + 0.035, -v["b"] / 2 - 0.035, 0.0]
    assert arm[2]["xyz"][0] + arm[2]["size"][0] / 2 == pytest.approx(v["l6"])   # the bucket's front face: the tip


def test_pinocchio_loads_the_geometry_models(tmp_path):
    model = load_model()
    path = _urdf(tmp_path, model)
    pm, collision, visual = pin.buildModelsFromUrdf(str(path), str(tmp_path), pin.JointModelFreeFlyer())
    n_shapes = sum(len(b.geometry) for b in model.bodies)
    assert collision.ngeoms == visual.ngeoms == n_shapes == 8         # base, four wheels, two lift arms and the bucket
    by_link = {pm.frames[g.parentFrame].name: g for g in collision.geometryObjects}
    np.testing.assert_allclose(by_link["base"].geometry.halfSide, [1.5, 0.8, 0.6])
    wheel = by_link["wheel_fl_link"].geometry
    assert (wheel.radius, wheel.halfLength) == (0.45, 0.125)
    # posed: base 1 m up, yawed 90 deg; the arm raised by 0.5 rad (q6 < 0 raises the tip)
    q = pin.neutral(pm)
    q[2] = 1.0
    q[3:7] = [0, 0, np.sin(np.pi / 4), np.cos(np.pi / 4)]     # x, y, z, w
    q[pm.joints[pm.getJointId("arm")].idx_q] = -0.5
    data, gdata = pm.createData(), pin.GeometryData(collision)
    pin.updateGeometryPlacements(pm, data, collision, gdata, q)
    ids = {pm.frames[g.parentFrame].name: k for k, g in enumerate(collision.geometryObjects)}   # the last per link
    M_wheel = gdata.oMg[ids["wheel_fl_link"]]
    np.testing.assert_allclose(abs(M_wheel.rotation[:, 2]), [1, 0, 0], atol=1e-12)   # axle along world x after the yaw
    f, e, d = (model.values()[k] for k in ("f", "e", "d"))
    np.testing.assert_allclose(M_wheel.translation, [-e, f, 1.0 - d], atol=1e-12)
    h, zp = (model.values()[k] for k in ("h", "arm_pivot_z"))
    for k, shape in enumerate(geometry.numeric(model)[[b.name for b in model.bodies].index("arm")]):
        g = next(i for i, o in enumerate(collision.geometryObjects) if o.name == f"arm_link_{k}")
        # the shape's centre: pivot + Ry(q) xyz in the base, then the base's pose (yawed: forward is world +y)
        x, y, z = shape["xyz"]
        xb, zb = h + np.cos(-0.5) * x + np.sin(-0.5) * z, zp - np.sin(-0.5) * x + np.cos(-0.5) * z
        np.testing.assert_allclose(gdata.oMg[g].translation, [-y, xb, 1.0 + zb], atol=1e-12)


def test_mujoco_loads_the_urdf_with_its_geometry(tmp_path):
    model = load_model()
    mj = mujoco.MjModel.from_xml_path(str(_urdf(tmp_path, model)))
    types = sorted(int(mj.geom_type[i]) for i in range(mj.ngeom))
    assert types == sorted([int(mujoco.mjtGeom.mjGEOM_BOX)] * 4 + [int(mujoco.mjtGeom.mjGEOM_CYLINDER)] * 4)
    cyl = [i for i in range(mj.ngeom) if mj.geom_type[i] == mujoco.mjtGeom.mjGEOM_CYLINDER]
    np.testing.assert_allclose(mj.geom_size[cyl, :2], [[0.45, 0.125]] * 4)
    boxes = sorted(tuple(mj.geom_size[i]) for i in range(mj.ngeom) if mj.geom_type[i] == mujoco.mjtGeom.mjGEOM_BOX)
    v = model.values()
    np.testing.assert_allclose(boxes, sorted([(1.5, 0.8, 0.6), (1.65, 0.035, 0.075), (1.65, 0.035, 0.075),
                                              (v["bucket_len"] / 4, v["b"] / 2 + 0.07, v["bucket_len"] / 4)]))
    arm = mj.body("arm_link")
    assert float(arm.mass[0]) == pytest.approx(model.values()["m6"])


def test_a_mesh_named_in_the_model_file_reaches_both_loaders(tmp_path):
    (tmp_path / "parts").mkdir()
    _tetra_stl(tmp_path / "parts" / "tip.stl")
    path = _variant(tmp_path, 'geometry = [{ box = ["l6", "eps", "eps"] },'
                              ' { mesh = "parts/tip.stl", scale = 2.0, origin = ["l6", 0, 0] }]')
    model = load_model(path)
    arm = model.bodies[[b.name for b in model.bodies].index("arm")]
    assert [s.kind for s in arm.geometry] == ["box", "mesh"]
    urdf_path = _urdf(tmp_path, model)
    assert 'filename="parts/tip.stl"' in urdf_path.read_text()
    pm, collision, visual = pin.buildModelsFromUrdf(str(urdf_path), str(tmp_path), pin.JointModelFreeFlyer())
    assert visual.ngeoms == len(model.bodies) + 1
    mesh = [g for g in visual.geometryObjects if g.meshPath.endswith(".stl")]
    assert len(mesh) == 1 and mesh[0].meshPath.endswith("tip.stl")
    np.testing.assert_allclose(mesh[0].meshScale, [2, 2, 2])
    mj = mujoco.MjModel.from_xml_path(str(urdf_path))
    assert mj.nmesh == 1 and mj.mesh_vertnum[0] == 4
    # the mesh as MuJoCo scaled it (and moved to its principal frame): the tetrahedron's
    # 0.5 m edges times 2, so three edges of 1 m and three of sqrt(2) m
    verts = mj.mesh_vert[mj.mesh_vertadr[0]:mj.mesh_vertadr[0] + 4].astype(float)
    edges = sorted(np.linalg.norm(verts[i] - verts[j]) for i in range(4) for j in range(i + 1, 4))
    np.testing.assert_allclose(edges, [1, 1, 1, 2**0.5, 2**0.5, 2**0.5], rtol=1e-6)


def test_geometry_does_not_enter_the_dynamics(tmp_path):
    plain = build_tree(load_model())
    drawn = build_tree(load_model(_variant(tmp_path, 'geometry = { sphere = 0.3, origin = [1, 0, 0] }')))
    for a, b in zip(plain.I, drawn.I):
        np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float))
    for a, b in zip(plain.Xtree, drawn.Xtree):
        np.testing.assert_array_equal(np.asarray(a, float), np.asarray(b, float))


@pytest.mark.parametrize("entry, message", [
    ('geometry = { cone = 1 }', "body[5] (arm).geometry.cone: unknown key"),
    ('geometry = { box = [1, 2] }', "body[5] (arm).geometry.box: expected a list of 3 lengths"),
    ('geometry = { box = [1, 2, -3] }', "body[5] (arm).geometry.box[2]: must be positive"),
    ('geometry = { box = [1, 2, 3], sphere = 1 }', "body[5] (arm).geometry: expected exactly one of"),
    ('geometry = { mesh = "nothere.stl" }', "body[5] (arm).geometry.mesh: 'nothere.stl': no such mesh file"),
    ('geometry = { mesh = "arm.dae" }', "body[5] (arm).geometry.mesh: 'arm.dae': only STL meshes"),
    ('geometry = { sphere = 1, rotation = [["z", 1]] }', "body[5] (arm).geometry.rotation: only box and mesh"),
    ('geometry = [{ box = [1, 1, 1] }, { cylinder = [1, 1], axis = "w" }]',
     "body[5] (arm).geometry[1].axis: must be one of x, y, z"),
    ('geometry = { box = ["l6", "eps", "nope"] }', "unknown parameter 'nope'"),
    ('geometry = []', "body[5] (arm).geometry: expected a shape table"),
])
def test_bad_geometry_is_one_line_naming_the_key(tmp_path, capsys, entry, message):
    path = _variant(tmp_path, entry)
    with pytest.raises(ModelError) as exc:
        load_model(path)
    assert message in str(exc.value) and "\n" not in str(exc.value)
    out = tmp_path / "x.urdf"
    assert main(["urdf", "--model", str(path), "--out", str(out)]) == 2
    assert not out.exists()
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and message in err
