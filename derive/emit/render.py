"""Render the expression graphs through the Jinja2 templates into generated/.

Logic lives here; templates/<target>/*.j2 only lay out code.  Output is
deterministic: no timestamps, no versions, only a content hash: sha256 over the
model file and the rendered files themselves, so a comment or a refactor in
derive/ that emits the same code changes nothing in generated/.  (The hash of
the sources, ``input_hash``, only decides whether a regeneration can be skipped:
ssmm/io.py remembers which content it produced.)  Files are written atomically,
and only after every file has rendered, so a failed run leaves the old files intact.
"""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import jinja2
import numpy as np

from ..model import ROOT, Model, build_tree
from .functions import ncontact
from .graph import Function
from .printers import NumPyPrinter
from .targets import TARGETS

TEMPLATES = ROOT / "templates"
GENERATOR = "ssmm derive (derive/emit/render.py)"


# stands for the content hash while the files are rendered (the hash is of the files)
CONTENT_PLACEHOLDER = "<content-hash>"


def input_hash(model: Model, sources: str | None = None) -> str:
    """sha256 over the model file, every derive/ source and template, and the
    paper check's model configuration: what the output can depend on (a cheap key);
    ``sources``: sources_hash() when the caller has it already."""
    sources = sources_hash() if sources is None else sources
    return hashlib.sha256(b"model\0" + model.path.read_bytes() + b"\0" + sources.encode()).hexdigest()


def sources_hash() -> str:
    """sha256 over every derive/ source and template and the paper check's model
    configuration: the derivation's code, whatever the model."""
    h = hashlib.sha256()
    files = sorted(list((ROOT / "derive").rglob("*.py")) + list(TEMPLATES.rglob("*.j2"))
                   + [ROOT / "models" / "paper_closed_forms.toml"])   # the paper check's configuration
    for f in files:
        h.update(f.relative_to(ROOT).as_posix().encode() + b"\0" + f.read_bytes() + b"\0")
    return h.hexdigest()


def _env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader(str(TEMPLATES)), undefined=jinja2.StrictUndefined,
                              keep_trailing_newline=True, trim_blocks=True, lstrip_blocks=True)


def _describe(fn: Function, printer_for, read, code: bool = True) -> dict:
    """Plain data for one function, printed for one target (code=False: the
    signature only, for the documentation)."""
    patterns = {p[0]: {"nrows": p[1], "ncols": p[2], "colptr": list(p[3]), "rowind": list(p[4])}
                for p in fn.patterns}
    if not code:
        return {"name": fn.name, "doc": fn.doc, "ops": fn.op_count(),
                "inputs": [{"name": n, "size": len(s)} for n, s in fn.inputs],
                "outputs": [{"name": n, "shape": list(shape), "pattern": patterns.get(n)}
                            for n, shape, _ in fn.outputs]}
    inputs = {}
    for name, syms in fn.inputs:
        for i, s in enumerate(syms):
            inputs[s] = read(name, i)
    pr = printer_for(inputs)
    body = [(s.name, pr._print(e)) for s, e in fn.body]
    outputs = []
    for name, shape, exprs in fn.outputs:
        outputs.append({"name": name, "shape": list(shape), "size": int(np.prod(shape)),
                        "shape_py": repr(tuple(int(x) for x in shape)),
                        "entries": [pr._print(e) for e in exprs], "pattern": patterns.get(name)})
    return {"name": fn.name, "doc": fn.doc, "ops": fn.op_count(),
            "inputs": [{"name": n, "size": len(s)} for n, s in fn.inputs],
            "outputs": outputs, "body": body,
            # C: behind SSMM_NO_DERIVATIVES (the contact Jacobians are small: the simulator's)
            "derivative": fn.name.endswith(("_derivatives", "_jacobian")) and fn.name not in IMPLICIT,
            "implicit": fn.name in IMPLICIT,      # C: behind SSMM_NO_IMPLICIT (large for many points)
            "state_jacobian": fn.name == STATE_JACOBIAN}   # C: also behind SSMM_NO_STATE_JACOBIAN (compile time)


# the functions only the simulator's implicit step calls (ssmm/sim/integrator.c, method 3)
IMPLICIT = ("contact_linearization", "contact_force_jacobian")
# the largest function by far (a build that does not call it may leave it out)
STATE_JACOBIAN = "state_derivative_jacobian"


def render_all(model: Model, functions: list[Function], extra: dict[str, str] | None = None,
               targets=None) -> dict[str, str]:
    """Relative path -> file text, for every target (or the named ``targets``) and ``extra``
    files (e.g. the paper check's report), with the manifest; each file's banner carries the
    content hash."""
    digest = CONTENT_PLACEHOLDER
    env = _env()
    meta = {"name": model.name, "nq": model.nq, "nv": model.nv, "nb": len(model.bodies),
            "bodies": [b.name for b in model.bodies],
            "joints": [b.name for b in model.bodies[1:]],
            "ncontact": ncontact(build_tree(model)),
            # [parameters] runtime: name and baked-in default of each entry of `params`
            "runtime": [{"name": n, "default": repr(v)} for n, v in zip(model.runtime, model.runtime_defaults())]}
    files = {}
    for target in (TARGETS[t] for t in (targets or TARGETS)):
        fns = [_describe(f, target.printer, target.read) for f in functions]
        for role, (template, _) in target.outputs.items():
            text = env.get_template(template).render(model=meta, functions=fns, generator=GENERATOR,
                                                     template=template, content_hash=digest)
            files[target.path(model.name, role)] = text
    files["README.md"] = env.get_template("docs/README.md.j2").render(
        model=meta, functions=[_describe(f, NumPyPrinter, lambda n, i: "", code=False) for f in functions],
        generator=GENERATOR, template="docs/README.md.j2", content_hash=digest)
    files.update(extra or {})
    content = content_hash(model, files)
    files = {p: t.replace(CONTENT_PLACEHOLDER, content) for p, t in files.items()}
    manifest = {"generator": GENERATOR, "model": model.name, "content_hash": content,
                "files": {p: hashlib.sha256(t.encode()).hexdigest() for p, t in sorted(files.items())}}
    files[f"manifest_{model.name}.json"] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    return files


def content_hash(model: Model, files: dict[str, str]) -> str:
    """sha256 over the model file and the rendered files (with the placeholder)."""
    h = hashlib.sha256(b"model\0" + model.path.read_bytes() + b"\0")
    for p, t in sorted(files.items()):
        h.update(p.encode() + b"\0" + t.encode() + b"\0")
    return h.hexdigest()


def verified_manifest(path: Path) -> dict | None:
    """The manifest at path when every file it lists (relative to its folder) matches its
    sha256, else None."""
    path = Path(path)
    try:
        manifest = json.loads(path.read_text())
        files = dict(manifest["files"])
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None
    for rel, sha in files.items():
        p = path.parent / rel
        if not p.is_file() or hashlib.sha256(p.read_bytes()).hexdigest() != sha:
            return None
    return manifest


def manifest_content(out_dir: Path, model: Model) -> str | None:
    """The content hash of the set in out_dir when every file matches its manifest, else None."""
    manifest = verified_manifest(Path(out_dir) / f"manifest_{model.name}.json")
    content = manifest.get("content_hash") if manifest else None
    return str(content) if content is not None else None
