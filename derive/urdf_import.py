"""URDF -> model file: ``ssmm import-urdf ROBOT.urdf [--overlay OVERLAY.toml] --out MODEL.toml``.

A URDF gives the tree (links, joints, origins, axes, limits, inertias, shapes); what it
lacks comes from a small overlay (TOML)::

    name = "husky_ur5"                       # optional (default: the robot's name)
    base = "base_link"                       # the floating base link (default: the root)
    [[attach]]                               # optional: another URDF mounted on a link
    urdf = "ur5_robot.urdf"                  # relative to the overlay
    parent = "top_plate_link"
    prefix = "ur5_"                          # optional: prepended to its link and joint names
    origin = [0.0, 0.0, 0.0]
    rpy = [0.0, 0.0, 0.0]
    [wheels]
    left = ["front_left_wheel", "rear_left_wheel"]      # joint (or child link) names
    right = ["front_right_wheel", "rear_right_wheel"]
    radius = 0.165                           # rim radius [m] (or a table joint -> radius)
    [base_contact]
    box = [0.99, 0.67, 0.39]                 # the base's contact box, centred on the base frame
    [contact]                                # copied into the model file (K, D, mu, wheel_contact)
    [gravity]                                # copied (default [0, 0, -9.81])

Mapping: the base link is the free body; every other moving joint is a body named after
the joint (the names a robot's JointState carries), its link kept as a frame of the same
name as the link; fixed joints are bodies on ``joint = "fixed"`` (merged on loading, kept
as frames named after their links).  Inertias are written about the centre of mass in
the link frame (the URDF's inertial rotation applied).  Shapes: boxes, spheres and
axis-aligned cylinders are copied; a link without one is drawn as the box of its inertia.

Refused with one line naming the element: mimic joints, floating or planar joints below
the base, a link with two parents (a closed loop), a moving link without mass.
"""
from __future__ import annotations

import math
import re
import sys
import sysconfig
import tomllib
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import InputError


class URDFError(InputError):
    """A URDF or overlay the importer cannot map; the message is one line naming the element."""


OVERLAY_KEYS = {"name", "base", "attach", "wheels", "base_contact", "contact", "gravity"}


@dataclass
class Link:
    name: str
    mass: float = 0.0
    com: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))   # about the com, link frame
    shapes: list = field(default_factory=list)


@dataclass
class JointSpec:
    name: str
    kind: str
    parent: str
    child: str
    xyz: np.ndarray
    rpy: np.ndarray
    axis: np.ndarray
    limit: dict


def _floats(text, n, where) -> np.ndarray:
    try:
        v = np.array([float(x) for x in (text or " ".join(["0"] * n)).split()])
    except ValueError:
        raise URDFError(f"{where}: expected {n} numbers, got {text!r}") from None
    if v.shape != (n,) or not np.all(np.isfinite(v)):
        raise URDFError(f"{where}: expected {n} finite numbers, got {text!r}")
    return v


def rpy_matrix(rpy) -> np.ndarray:
    """URDF's R = Rz(yaw) Ry(pitch) Rx(roll): child axes in parent coordinates."""
    r, p, y = rpy
    cr, sr, cp, sp_, cy, sy = math.cos(r), math.sin(r), math.cos(p), math.sin(p), math.cos(y), math.sin(y)
    return np.array([[cy * cp, cy * sp_ * sr - sy * cr, cy * sp_ * cr + sy * sr],
                     [sy * cp, sy * sp_ * sr + cy * cr, sy * sp_ * cr - cy * sr],
                     [-sp_, cp * sr, cp * cr]])


def _origin(el, where):
    o = el.find("origin") if el is not None else None
    if o is None:
        return np.zeros(3), np.zeros(3)
    return _floats(o.get("xyz"), 3, f"{where}/origin@xyz"), _floats(o.get("rpy"), 3, f"{where}/origin@rpy")


def _shape(el, where):
    """A <visual>'s shape as a model-file geometry table, or None when it cannot be copied."""
    xyz, rpy = _origin(el, where)
    g = el.find("geometry")
    if g is None or len(g) == 0:
        return None
    s = g[0]
    R = rpy_matrix(rpy)
    if s.tag == "box":
        return {"box": list(_floats(s.get("size"), 3, f"{where}/box@size")), "origin": list(xyz),
                "rpy": list(rpy)}
    if s.tag == "sphere":
        return {"sphere": float(s.get("radius")), "origin": list(xyz)}
    if s.tag == "cylinder":
        a = R[:, 2]
        k = int(np.argmax(np.abs(a)))
        if abs(abs(a[k]) - 1.0) > 1e-9:
            return None
        return {"cylinder": [float(s.get("radius")), float(s.get("length"))], "origin": list(xyz), "axis": "xyz"[k]}
    return None                                   # meshes: drawn as the box of the inertia


def _link(el) -> Link:
    name = el.get("name")
    where = f"link {name!r}"
    out = Link(name)
    inertial = el.find("inertial")
    if inertial is not None:
        m = inertial.find("mass")
        out.mass = float(m.get("value")) if m is not None else 0.0
        if not (math.isfinite(out.mass) and out.mass >= 0):
            raise URDFError(f"{where}/inertial/mass: must be a finite number >= 0, got {out.mass}")
        xyz, rpy = _origin(inertial, f"{where}/inertial")
        i = inertial.find("inertia")
        comps = {k: float(i.get(k, 0.0)) if i is not None else 0.0 for k in ("ixx", "iyy", "izz", "ixy", "ixz", "iyz")}
        Ii = np.array([[comps["ixx"], comps["ixy"], comps["ixz"]], [comps["ixy"], comps["iyy"], comps["iyz"]],
                       [comps["ixz"], comps["iyz"], comps["izz"]]])
        R = rpy_matrix(rpy)
        out.com, out.inertia = xyz, R @ Ii @ R.T
    for k, v in enumerate(el.findall("visual")):
        s = _shape(v, f"{where}/visual[{k}]")
        if s is not None:
            out.shapes.append(s)
    return out


def _joint(el) -> JointSpec:
    name = el.get("name")
    where = f"joint {name!r}"
    kind = el.get("type")
    if el.find("mimic") is not None:
        raise URDFError(f"{where}/mimic: mimic joints are not supported (one degree of freedom per joint)")
    if kind not in ("revolute", "continuous", "prismatic", "fixed"):
        raise URDFError(f"{where}: type {kind!r} is not supported (revolute, continuous, prismatic, fixed; "
                        "the floating base is the overlay's `base`)")
    parent, child = el.find("parent"), el.find("child")
    if parent is None or child is None:
        raise URDFError(f"{where}: needs <parent link=...> and <child link=...>")
    xyz, rpy = _origin(el, where)
    ax = el.find("axis")
    axis = _floats(ax.get("xyz") if ax is not None else "1 0 0", 3, f"{where}/axis@xyz")
    lim = el.find("limit")
    limit = {}
    if lim is not None:
        for k in ("lower", "upper", "velocity", "effort"):
            if lim.get(k) is not None:
                limit[k] = float(lim.get(k))
    if kind == "continuous":
        limit.pop("lower", None)
        limit.pop("upper", None)
    return JointSpec(name, kind, parent.get("link"), child.get("link"), xyz, rpy, axis, limit)


def parse_urdf(path: Path) -> tuple[str, dict, list]:
    """(robot name, links by name, joints in file order)."""
    try:
        root = ET.parse(path).getroot()
    except (ET.ParseError, OSError) as exc:
        raise URDFError(f"{path}: not a readable URDF ({exc})") from None
    if root.tag != "robot":
        raise URDFError(f"{path}: the root element is <{root.tag}>, not <robot>")
    links = {}
    for el in root.findall("link"):
        lk = _link(el)
        links[lk.name] = lk
    joints = [_joint(el) for el in root.findall("joint")]
    return root.get("name", path.stem), links, joints


def _ident(name: str) -> str:
    s = re.sub(r"\W", "_", name)
    return s if s and not s[0].isdigit() else f"_{s}"


def _num(x: float) -> str:
    x = float(x) + 0.0
    return repr(0.0 if abs(x) < 1e-15 else x)


def _vec(v) -> str:
    return "[" + ", ".join(_num(x) for x in v) + "]"


def _inertia_box(m: float, I: np.ndarray):
    """Edges and rotation (rpy) of the uniform box with inertia I about its centre."""
    w, V = np.linalg.eigh(I)
    if np.linalg.det(V) < 0:
        V[:, 0] = -V[:, 0]
    edges = [math.sqrt(max(6 * (w[(k + 1) % 3] + w[(k + 2) % 3] - w[k]) / m, 1e-6)) for k in range(3)]
    pitch = math.atan2(-V[2, 0], math.hypot(V[0, 0], V[1, 0]))
    roll, yaw = math.atan2(V[2, 1], V[2, 2]), math.atan2(V[1, 0], V[0, 0])
    return edges, [roll, pitch, yaw]


def _tree(links: dict, joints: list, base: str, where: Path) -> list:
    """The joints in a parent-before-child order from the base; checks the tree."""
    by_child = {}
    for j in joints:
        if j.child in by_child:
            raise URDFError(f"{where}: joint {j.name!r}: link {j.child!r} has two parents (a closed loop)")
        for end in (j.parent, j.child):
            if end not in links:
                raise URDFError(f"{where}: joint {j.name!r}: unknown link {end!r}")
        by_child[j.child] = j
    if base not in links:
        raise URDFError(f"{where}: base link {base!r} is not in the URDF (links: {', '.join(list(links)[:8])} ...)")
    if base in by_child:
        raise URDFError(f"{where}: base link {base!r} has a parent joint {by_child[base].name!r}: choose the "
                        "root link as the base (its ancestors are not imported)")
    order, frontier = [], [base]
    while frontier:
        p = frontier.pop(0)
        for j in joints:
            if j.parent == p:
                order.append(j)
                frontier.append(j.child)
    return order


def _overlay(path: Path | None) -> dict:
    if path is None:
        return {}
    try:
        doc = tomllib.loads(Path(path).read_text())
    except (OSError, tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise URDFError(f"{path}: not a readable TOML overlay ({exc})") from None
    unknown = sorted(set(doc) - OVERLAY_KEYS)
    if unknown:
        raise URDFError(f"{path}: {unknown[0]}: unknown key (keys: {', '.join(sorted(OVERLAY_KEYS))})")
    return doc


ROBOT_DATA = "example-robot-data:"


def resolve(name: str, base: Path, where: str) -> Path:
    """A URDF path: relative to ``base``, or ``example-robot-data:<robot>/urdf/<file>`` in the
    robots folder that the example-robot-data wheel installs (cmeel.prefix/share/...)."""
    if not name.startswith(ROBOT_DATA):
        p = Path(name)
        return p if p.is_absolute() else base / p
    rel = name[len(ROBOT_DATA):].lstrip("/")
    for entry in [sysconfig.get_paths()["purelib"]] + sys.path:
        p = Path(entry) / "cmeel.prefix" / "share" / "example-robot-data" / "robots" / rel
        if p.is_file():
            return p
    raise URDFError(f"{where}: {name!r} not found (is example-robot-data installed? `pip install -e '.[dev]'`)")


def compose(urdf: Path, overlay: dict, overlay_path: Path | None) -> tuple[str, dict, list]:
    """The URDF with the overlay's attachments mounted (each by a fixed joint)."""
    name, links, joints = parse_urdf(urdf)
    for k, a in enumerate(overlay.get("attach", [])):
        where = f"{overlay_path}: attach[{k}]"
        if not isinstance(a, dict) or "urdf" not in a or "parent" not in a:
            raise URDFError(f"{where}: expected a table with urdf and parent")
        sub = resolve(str(a["urdf"]), Path(overlay_path).parent if overlay_path is not None else Path.cwd(),
                      f"{where}.urdf")
        _, sl, sj = parse_urdf(sub)
        pre = a.get("prefix", "")
        if pre:
            sl = {pre + n: Link(pre + n, lk.mass, lk.com, lk.inertia, lk.shapes) for n, lk in sl.items()}
            sj = [JointSpec(pre + j.name, j.kind, pre + j.parent, pre + j.child, j.xyz, j.rpy, j.axis, j.limit)
                  for j in sj]
        clash = sorted((set(sl) & set(links)) | ({j.name for j in sj} & {j.name for j in joints}))
        if clash:
            raise URDFError(f"{where}: name {clash[0]!r} is in both URDFs")
        if a["parent"] not in links:
            raise URDFError(f"{where}.parent: unknown link {a['parent']!r}")
        roots = [n for n in sl if n not in {j.child for j in sj}]
        if len(roots) != 1:
            raise URDFError(f"{where}: {sub} has {len(roots)} root links")
        links.update(sl)
        joints = joints + [JointSpec(f"{roots[0]}_mount", "fixed", a["parent"], roots[0],
                                     np.array(a.get("origin", [0, 0, 0]), float),
                                     np.array(a.get("rpy", [0, 0, 0]), float), np.array([1.0, 0, 0]), {})] + sj
    return name, links, joints


def to_model_toml(urdf: Path, overlay_path: Path | None = None) -> str:
    """The model file's text for a URDF and its overlay."""
    urdf = Path(urdf)
    overlay = _overlay(overlay_path)
    robot, links, joints = compose(urdf, overlay, overlay_path)
    roots = [n for n in links if n not in {j.child for j in joints}]
    base = overlay.get("base", roots[0] if roots else None)
    order = _tree(links, joints, base, urdf)
    wheels = overlay.get("wheels", {})
    by_link = {j.child: j.name for j in joints}
    sides = {}
    for side in ("left", "right"):
        for n in wheels.get(side, []):
            jn = by_link.get(n, n)
            if jn not in {j.name for j in joints}:
                raise URDFError(f"{overlay_path}: wheels.{side}: unknown joint or link {n!r}")
            sides[jn] = side
    radius = wheels.get("radius")
    name = overlay.get("name", _ident(robot))
    out = [f"# Imported from {urdf.name} by `ssmm import-urdf`" + (f" with {Path(overlay_path).name}" if overlay_path else ""),
           "# (derive/urdf_import.py).  SI units; frames are the URDF's link frames.",
           f'name = "{name}"', "", "[parameters]", "", "[gravity]",
           f"vector = {_vec(overlay.get('gravity', {}).get('vector', [0.0, 0.0, -9.81]))}"]
    contact = dict(overlay.get("contact", {}))
    if sides:
        contact.setdefault("wheel_contact", "rim")
    if contact:
        out += ["", "[contact]"] + [f"{k} = {_toml_value(v)}" for k, v in contact.items()]
    if sides:
        names = {j.name: _ident(j.name) for j in joints}
        out += ["", "[drive]",
                "left = [" + ", ".join(f'"{names[j]}"' for j in sides if sides[j] == "left") + "]",
                "right = [" + ", ".join(f'"{names[j]}"' for j in sides if sides[j] == "right") + "]"]
    body_name = {base: _ident(base)}
    frames = []
    out += _body_toml(links[base], _ident(base), None, "free", None, overlay, None, None)
    for j in order:
        lk = links[j.child]
        bname = _ident(lk.name) if j.kind == "fixed" else _ident(j.name)
        body_name[j.child] = bname
        if j.kind != "fixed" and lk.mass <= 0:
            raise URDFError(f"{urdf}: link {lk.name!r}: a moving link needs a mass > 0 (joint {j.name!r})")
        if j.kind != "fixed" and _ident(lk.name) != bname:
            frames.append((_ident(lk.name), bname))
        r = None
        if j.name in sides:
            r = radius.get(j.name, radius.get(lk.name)) if isinstance(radius, dict) else radius
            if r is None:
                cyl = [s for s in lk.shapes if "cylinder" in s]
                r = cyl[0]["cylinder"][0] if cyl else None
            if r is None:
                raise URDFError(f"{overlay_path}: wheels.radius: no radius for wheel {j.name!r}")
        out += _body_toml(lk, bname, body_name[j.parent], j.kind, j, overlay, r, urdf)
    for fname, body in frames:
        out += ["", "[[frame]]", f'name = "{fname}"', f'body = "{body}"']
    return "\n".join(out) + "\n"


def _toml_value(v) -> str:
    if isinstance(v, str):
        return f'"{v}"'
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, list):
        return _vec(v)
    return _num(v) if isinstance(v, float) else str(v)


def _body_toml(lk: Link, name: str, parent, kind: str, j, overlay: dict, wheel_radius, urdf) -> list:
    out = ["", "[[body]]", f'name = "{name}"']
    if parent is not None:
        out.append(f'parent = "{parent}"')
    out.append(f'joint = "{kind}"')
    if j is not None:
        if kind != "fixed":
            a = j.axis / np.linalg.norm(j.axis) if np.linalg.norm(j.axis) > 0 else j.axis
            if np.linalg.norm(j.axis) == 0:
                raise URDFError(f"{urdf}: joint {j.name!r}/axis: the axis must not be zero")
            out.append(f"axis = {_vec(a)}")
        out.append(f"origin = {_vec(j.xyz)}")
        if np.any(j.rpy != 0):
            out.append(f"rpy = {_vec(j.rpy)}")
        lim = {k: v for k, v in j.limit.items() if kind != "fixed"}
        if lim:
            out.append("limit = { " + ", ".join(f"{k} = {_num(v)}" for k, v in lim.items()) + " }")
    if lk.mass > 0:
        I = lk.inertia
        out += [f"mass = {_num(lk.mass)}", f"com = {_vec(lk.com)}",
                f"inertia = {{ ixx = {_num(I[0, 0])}, iyy = {_num(I[1, 1])}, izz = {_num(I[2, 2])}, "
                f"ixy = {_num(I[0, 1])}, ixz = {_num(I[0, 2])}, iyz = {_num(I[1, 2])} }}"]
        if _violates_triangle(I):
            out.append("idealised = true          # the URDF's inertia is not that of a real solid")
    if parent is None and "base_contact" in overlay:
        box = overlay["base_contact"].get("box")
        out.append(f"contact = {{ box_corners = {_vec(box)} }}")
    elif wheel_radius is not None:
        out.append(f"contact = {{ rim = {_num(wheel_radius)} }}")
    shapes = lk.shapes
    if not shapes and lk.mass > 0:
        edges, rpy = _inertia_box(lk.mass, lk.inertia)
        shapes = [{"box": edges, "origin": list(lk.com), "rpy": rpy}]
    if shapes:
        out.append("geometry = [")
        for s in shapes:
            items = [(k, v) for k, v in s.items() if not (k == "rpy" and not any(v))]
            out.append("    { " + ", ".join(f"{'rotation' if k == 'rpy' else k} = {_shape_value(k, v)}"
                                            for k, v in items) + " },")
        out.append("]")
    return out


def _shape_value(k, v):
    if k == "rpy":        # geometry takes rotation pairs: URDF rpy = z(yaw), y(pitch), x(roll)
        r, p, y = v
        return "[" + ", ".join(f'["{a}", {_num(ang)}]' for a, ang in (("z", y), ("y", p), ("x", r))) + "]"
    return _toml_value(v) if not isinstance(v, (int, float)) else _num(v)


def _violates_triangle(I) -> bool:
    w = np.linalg.eigvalsh(I)
    return bool(w[0] + w[1] < w[2] * (1 - 1e-9) or w[0] <= 0)
