"""The frames the page draws as triads (x red, y green, z blue): the base's own frame and
the model's named frames (``model.frames``, derive/fixed.py: sensor mounts, tools), each
on its body, its origin and axes in that body's frame as floats (derive/urdf.py evaluates
them for the URDF and the bag's /tf_static: the same numbers)."""
from __future__ import annotations

from derive.model import Model
from derive.urdf import _frame_numeric


def named_frames(model: Model) -> list[dict]:
    """[{"name", "body", "origin", "R"}]: R the frame's axes in the body frame, row-major."""
    out = [{"name": model.bodies[0].name, "body": 0, "origin": [0.0, 0.0, 0.0],
            "R": [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]}]
    for f in model.frames:
        o, E = _frame_numeric(model, f, None)          # E: body coordinates -> frame coordinates
        out.append({"name": f.name, "body": int(f.body), "origin": [float(x) for x in o],
                    "R": [float(x) for x in E.T.ravel()]})
    return out
