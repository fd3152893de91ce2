"""The ground law and the quaternion rotation have one home, derive/ (derive/ground.py,
derive/spatial.py), reaching the runtime through generated code or an import: no Python
or C file under ssmm/ writes its own ground height, bump, ground normal or quaternion
rotation matrix.  A text check; the patterns are shown to catch the copies the runtime
used to hold (ssmm/sim/integrator.c's ground_height and tangent frame, residual.py's
_height and quat_rot, the NMPC plant's and the synthetic logs' ground normal)."""
from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SUFFIXES = (".py", ".c", ".h")

# a quaternion's rotation matrix written out: its diagonal as 1 - 2 (b² + c²) ...
DIAGONAL = re.compile(r"1\s*-\s*2\s*\*\s*\(\s*(\w+)\s*\*\s*\1\s*\+\s*(\w+)\s*\*\s*\2\s*\)")
PATTERNS = {
    "a ground height function": re.compile(
        r"^\s*(?:def\s+\w*height\w*\s*\(\s*(?:ground|g)\b|(?:static\s+)?(?:inline\s+)?double\s+\w*height\w*\s*\()",
        re.M),
    "the Gaussian bump (exp of a squared distance)": re.compile(
        r"exp\s*\(\s*-\s*\(\s*\(?\s*\w+\s*(?:-\s*\w+\s*\)\s*\*\*\s*2|\*\s*\w+)\s*\+"),
    "a ground normal written out (sqrt(1 + hx² + hy²))": re.compile(
        r"sqrt\s*\(\s*1(?:\.0)?\s*\+\s*(\w+)\s*\*\s*\1\s*\+\s*(\w+)\s*\*\s*\2"),
    "a ground normal written out ([-hx, -hy, 1])": re.compile(r"\[\s*-\s*\w+\s*,\s*-\s*\w+\s*,\s*1(?:\.0)?\s*\]"),
    "a quaternion-to-rotation function": re.compile(
        r"^\s*(?:def|(?:static\s+)?(?:inline\s+)?void)\s+\w*quat\w*(?:rot|mat)\w*\s*\(", re.M),
    "a rotation matrix diagonal w² + x² - y² - z²": re.compile(
        r"(\w+)\s*\*\s*\1\s*\+\s*(\w+)\s*\*\s*\2\s*-\s*(\w+)\s*\*\s*\3\s*-\s*(\w+)\s*\*\s*\4"),
}


def copies(text: str) -> list[str]:
    """What of the ground law or the quaternion rotation `text` writes itself."""
    found = [what for what, pat in PATTERNS.items() if pat.search(text)]
    pairs = {frozenset(m.groups()) for m in DIAGONAL.finditer(text)}
    if len(pairs) >= 3:         # all three diagonal entries: a whole rotation matrix
        found.append("a quaternion's rotation matrix (1 - 2 (b² + c²) on the diagonal)")
    return found


def runtime_files(root: Path) -> list[Path]:
    return sorted(p for p in (root / "ssmm").rglob("*") if p.suffix in SUFFIXES and p.is_file())


def test_no_second_copy_under_ssmm():
    files = runtime_files(ROOT)
    assert len(files) > 50 and any(p.name == "integrator.c" for p in files)
    found = {str(p.relative_to(ROOT)): c for p in files if (c := copies(p.read_text(encoding="utf-8")))}
    assert found == {}


# what the runtime used to hold (from its history): each must be caught
OLD_COPIES = {
    "integrator.c ground_height": """
static double ground_height(const double *g, double x, double y)
{
    double dx = x - g[4], dy = y - g[5];
    return g[0] + g[1] * x + g[2] * y + g[3] * exp(-(dx * dx + dy * dy) / (2 * g[6] * g[6]));
}""",
    "integrator.c tangent frame": """
        double e = g[3] * exp(-(dx * dx + dy * dy) / (2 * s2));
        double n1 = sqrt(1 + hx * hx + hy * hy), m1 = sqrt(1 + hx * hx);""",
    "residual.py _height": """
def _height(ground, x, y):
    z0, sx, sy, A, bx, by, sig = ground
    return z0 + sx * x + sy * y + A * np.exp(-((x - bx) ** 2 + (y - by) ** 2) / (2 * sig * sig))""",
    "residual.py quat_rot": """
def quat_rot(q):
    w, x, y, z = q.T
    return np.moveaxis(np.array([
        [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
        [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
        [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]), (0, 1), (-2, -1))""",
    "a quaternion rotation without a function name": """
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                  [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                  [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])""",
    "derive's own diagonal form": "r00 = (qw * qw + qx * qx - qy * qy - qz * qz) / n",
    "plant.py ground normal": """
    n = np.array([-hx, -hy, 1.0], dtype=float)
    n /= np.linalg.norm(n)""",
    "plant.py height along the normal": "above = (q[2] - h) / math.sqrt(1 + hx * hx + hy * hy)",
    "synth.py plane normal": "n = np.array([-sx, -sy, 1.0]) / math.sqrt(1 + sx * sx + sy * sy)",
}


@pytest.mark.parametrize("name", sorted(OLD_COPIES))
def test_the_check_catches_the_old_copies(name):
    assert copies(OLD_COPIES[name]), name


def test_the_check_passes_what_is_not_a_copy():
    """Calls of derive's functions, a heading from two rotation entries, a smoothing lag."""
    text = """
h, hx, hy = height_and_slope(ground, x, y)
n = np.array(frame(hx, hy)[0], dtype=float)
R = sv.rotations(q[:, 3:7])
heading = 1 - 2 * (qy * qy + qz * qz), 2 * (qx * qy + qw * qz)
a = math.exp(-dt / T)
"""
    assert copies(text) == []
