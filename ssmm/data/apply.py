"""``ssmm identify --apply``: write the identified effects into the model file's
[effects] section and regenerate the code — all or nothing.

1. The new model text (the old text plus one ``[effects.<id>]`` table per effect)
   is validated by loading it from a temporary file before anything is written.
2. The model file is replaced atomically (temporary file + rename).
3. The code is rendered in memory (a failure leaves every file untouched), then
   written file by file, each atomically; if any write fails, the files already
   written get their old contents back.
4. The regenerated NumPy ``inverse_dynamics`` must agree with the residual's own
   derivation on samples of the log (the effect is really in the code).
If step 3 or 4 fails, the model file is restored and ApplyError is raised.

Output folder: generated/ for the built-in model, else ``generated/`` beside the
model file.
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import numpy as np

from derive.model import DEFAULT_MODEL, ModelError, load_model

from .errors import ApplyError


def _fmt(x: float) -> str:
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
    from derive.emit.pipeline import GENERATED
    model_path = Path(model_path)
    if model_path.resolve() == DEFAULT_MODEL.resolve():
        return GENERATED
    return model_path.parent / "generated"


def new_model_text(model_path: Path, effects: list, log_name: str) -> str:
    """The model file's text with the effects (entries of the identify result) appended."""
    from derive import effects as fx
    text = Path(model_path).read_text(encoding="utf-8")
    model = load_model(model_path)
    values, notes = {}, {}
    for e in effects:
        eff = fx.EFFECTS[e["id"]]
        vals = dict(e["parameters"])
        for c in eff.constants:
            vals[c.name] = e.get("constants", {}).get(c.name, c.default)
        values[e["id"]] = vals
        notes[e["id"]] = {p.name: f"± {e['uncertainty'].get(p.name, float('nan')):.3g} {p.unit}"
                          for p in eff.params}
        if e["id"] in model.effects:
            raise ApplyError(f"{model_path}: effects.{e['id']}: already in the model file")
    header = f"# identified by `ssmm identify` from {log_name}\n"
    return text.rstrip("\n") + "\n\n" + header + effects_toml(values, notes)


def _validate_text(text: str, like: Path):
    """Load the new text from a temporary file beside the model (ModelError on a problem)."""
    fd, tmp = tempfile.mkstemp(prefix=f".{like.stem}.", suffix=".toml", dir=like.parent)
    os.close(fd)
    try:
        Path(tmp).write_text(text, encoding="utf-8")
        return load_model(tmp)
    finally:
        os.unlink(tmp)


def regenerate_all_or_nothing(model, out_dir: Path):
    """(written paths, old contents by path); nothing is written if rendering fails."""
    from derive.emit.pipeline import render_model

    from ..io import write_atomic
    files = render_model(model)            # raises before anything is written
    old, written = {}, []
    try:
        for rel, text in sorted(files.items()):
            p = out_dir / rel
            old[rel] = p.read_bytes() if p.is_file() else None
            if old[rel] is not None and old[rel] == text.encode("utf-8"):
                continue
            write_atomic(p, text)
            written.append(rel)
    except BaseException:
        _restore(out_dir, old, written)
        raise
    return written, old


def _restore(out_dir, old, written):
    from ..io import write_atomic
    for rel in written:
        p = out_dir / rel
        if old.get(rel) is None:
            try:
                p.unlink()
            except OSError:
                pass
        else:
            write_atomic(p, old[rel])


def check_generated(out_dir: Path, model, sig, n: int = 200) -> float:
    """Largest relative difference between the regenerated NumPy inverse dynamics and the
    residual's kernel on n samples of the log."""
    from ..backends import load_model as load_generated
    from .residual import kernel
    gm = load_generated(model.name, "numpy", out_dir)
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
    original = model_path.read_bytes()
    text = new_model_text(model_path, effects, log_name)
    try:
        _validate_text(text, model_path)
    except ModelError as exc:
        raise ApplyError(f"{model_path}: the identified effects do not make a valid model ({exc}); "
                         "model file untouched") from None
    from ..io import write_atomic
    out_dir = output_dir(model_path)
    write_atomic(model_path, text)
    try:
        model = load_model(model_path)
        if regenerate is None:
            written, old = regenerate_all_or_nothing(model, out_dir)
        else:
            written, old = regenerate(model, out_dir)
        if sig is not None:
            try:
                err = check_generated(out_dir, model, sig)
            except Exception as exc:
                _restore(out_dir, old, written)
                raise ApplyError(f"{out_dir}: the regenerated code cannot be loaded ({exc}); "
                                 "model file and code restored") from None
            if err > 1e-6:
                _restore(out_dir, old, written)
                raise ApplyError(f"{out_dir}: the regenerated inverse dynamics differs from the derivation "
                                 f"by {err:.2g}; model file and code restored")
    except ApplyError:
        write_atomic(model_path, original)
        raise
    except BaseException as exc:
        write_atomic(model_path, original)
        if isinstance(exc, (KeyboardInterrupt, SystemExit)):
            raise
        raise ApplyError(f"{model_path}: regenerating the code failed ({exc.__class__.__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''}); model file restored") from None
    return {"model": str(model_path), "generated": str(out_dir), "effects": [e["id"] for e in effects],
            "written": written}
