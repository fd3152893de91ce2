"""``ssmm identify --apply``: write the identified effects into the model file's
[effects] section and regenerate the code — all or nothing.

1. The new model text (the old text plus one ``[effects.<id>]`` table per effect)
   is validated by loading it from a temporary file before anything is written.
2. The code is rendered in memory from it.
3. The rendered NumPy ``inverse_dynamics`` must agree with the residual's own
   derivation on samples of the log (the effect is really in the code).
4. The model file and the generated set are written in one transaction
   (ssmm/transaction.py: staged beside the targets, swapped in by renames
   under a journal in the output folder): a failure or SIGINT/SIGTERM rolls all of
   it back; a process killed outright is rolled back or finished by the next run.
If any step fails, nothing is written and ApplyError is raised.

Output folder: generated/ for the built-in model, else ``generated/`` beside the
model file.
"""
from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from derive import effects as fx
from derive.emit.pipeline import render_model
from derive.emit.targets import TARGETS
from derive.model import DEFAULT_MODEL, GENERATED, ModelError, load_model

from .. import io
from ..backends import import_file
from .errors import ApplyError
from .kernels import kernel


def _fmt(x) -> str:
    if isinstance(x, str):                 # an option (a joint's name)
        return '"' + x.replace("\\", "\\\\").replace('"', '\\"') + '"'
    return f"{float(x):.6g}" if abs(float(x)) >= 1e-3 or float(x) == 0 else repr(float(x))


def effects_toml(effects: dict, notes: dict | None = None) -> str:
    """[effects.<id>] tables for {id: {name: value}}; notes: {id: {name: comment}}."""
    out = []
    for eid, params in effects.items():
        out.append(f"[effects.{eid}]")
        for k, v in params.items():
            c = (notes or {}).get(eid, {}).get(k)
            out.append(f"{k} = {_fmt(v)}" + (f"   # {c}" if c else ""))
        out.append("")
    return "\n".join(out)


def output_dir(model_path: Path) -> Path:
    model_path = Path(model_path)
    if model_path.resolve() == DEFAULT_MODEL.resolve():
        return GENERATED
    return model_path.parent / "generated"


def new_model_text(model_path: Path, effects: list, log_name: str) -> str:
    """The model file's text with the effects (entries of the identify result) appended."""
    text = Path(model_path).read_text(encoding="utf-8")
    model = load_model(model_path)
    values, notes = {}, {}
    for e in effects:
        eid = e.get("effect", e["id"])      # a candidate in another joint is "<id>@<joint>"
        eff = fx.EFFECTS[eid].for_model(model)
        vals = dict(e["parameters"])
        for c in eff.constants:
            vals[c.name] = e.get("constants", {}).get(c.name, c.default)
        vals.update(e.get("options", {}))
        if eid in model.effects:
            raise ApplyError(f"{model_path}: effects.{eid}: already in the model file")
        if eid in values:
            raise ApplyError(f"{model_path}: effects.{eid}: identified in two joints; a model file holds it in one")
        values[eid] = vals
        notes[eid] = {p.name: f"± {e['uncertainty'].get(p.name, float('nan')):.3g} {p.unit}"
                      for p in eff.params}
    header = f"# identified by `ssmm identify` from {log_name}\n"
    return text.rstrip("\n") + "\n\n" + header + effects_toml(values, notes)


@contextlib.contextmanager
def _model_from_text(text: str, like: Path):
    """The new text loaded from a temporary file beside the model (ModelError on a
    problem); the file lives while the block runs (the input hash reads it)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{like.stem}.", suffix=".toml", dir=like.parent)
    os.close(fd)
    try:
        Path(tmp).write_text(text, encoding="utf-8")
        try:
            model = load_model(tmp)
        except ModelError as exc:
            raise ModelError(str(exc).replace(tmp, str(like))) from None
        yield model
    finally:
        os.unlink(tmp)


def regenerate_all_or_nothing(model, out_dir: Path, model_path: Path | None = None,
                              text: str | None = None, check=None):
    """Render the code of `model`, run `check(files)` on it, then write the model text
    (when given) and the generated set in one transaction (ssmm/io.py): all of it or
    nothing.  Returns the paths written, relative to out_dir (the model file by its path)."""
    files = render_model(model, store=io.store_dir())      # raises before anything is written
    if check is not None:
        check(files)
    return io.regenerate(model, out_dir, also={model_path: text} if model_path is not None else None,
                      files=files)[1]


def check_generated(files: dict, model, sig, n: int = 200) -> float:
    """Largest relative difference between the rendered NumPy inverse dynamics (files:
    relative path -> text) and the residual's kernel on n samples of the log."""
    with tempfile.TemporaryDirectory(prefix="ssmm-apply-check-") as d:
        rel = TARGETS["numpy"].path(model.name)
        (Path(d) / rel).parent.mkdir()
        (Path(d) / rel).write_text(files[rel], encoding="utf-8")
        gm = import_file(Path(d) / rel, f"ssmm_apply_check_{model.name}")
    idx = np.linspace(0, len(sig.t) - 1, min(n, len(sig.t))).astype(int)
    q, v, vd = sig.q[idx], sig.v[idx], sig.vdot[idx]
    a = gm.inverse_dynamics(q, v, vd, np.zeros((len(idx), 6 * len(model.bodies))),
                            np.tile(model.gravity, (len(idx), 1)))
    b = kernel(model)(q, v, vd)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1.0))


def apply(model_path: Path, result: dict, log_name: str, sig=None, regenerate=None) -> dict:
    """Write the physical effects of an identify result into the model file and regenerate.
    Returns {"model": path, "generated": dir, "effects": [...], "written": [...]}."""
    model_path = Path(model_path)
    effects = [e for e in result["effects"] if not e.get("measurement")]
    if not effects or result["outcome"] != "effect_found":
        return {"model": str(model_path), "generated": None, "effects": [], "written": [],
                "note": f"nothing applied (outcome {result['outcome']})"}
    text = new_model_text(model_path, effects, log_name)
    out_dir = output_dir(model_path)
    io.recover(out_dir)

    def check(files):
        if sig is None:
            return
        try:
            err = check_generated(files, model, sig)
        except Exception as exc:
            raise ApplyError(f"{out_dir}: the regenerated code cannot be loaded ({exc}); "
                             "model file and code untouched") from None
        if err > 1e-6:
            raise ApplyError(f"{out_dir}: the regenerated inverse dynamics differs from the derivation "
                             f"by {err:.2g}; model file and code untouched")
    try:
        with _model_from_text(text, model_path) as model:
            # (model.path is the temporary file with the new text: the input hash reads it)
            written = (regenerate or regenerate_all_or_nothing)(model, out_dir, model_path, text, check)
    except ModelError as exc:
        raise ApplyError(f"{model_path}: the identified effects do not make a valid model ({exc}); "
                         "model file untouched") from None
    except ApplyError:
        raise
    except Exception as exc:
        raise ApplyError(f"{model_path}: regenerating the code failed ({exc.__class__.__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''}); model file and code untouched") from None
    return {"model": str(model_path), "generated": str(out_dir), "effects": [e["id"] for e in effects],
            "written": written}
