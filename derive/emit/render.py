"""Render the expression graphs through the Jinja2 templates into generated/.

Logic lives here; a target's templates (derive/emit/targets/<target>/*.j2) only lay out code.  Output is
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
from . import keys
from .functions import ncontact
from .graph import Function
from .registry import declaration
from .targets import FOLDER, TARGETS
from .targets.python.printer import NumPyPrinter

# the targets' templates are named relative to their folder ("c/model.c.j2"); the generated set's
# README (not a target) is derive/emit/docs/README.md.j2
TEMPLATES = (FOLDER, Path(__file__).resolve().parent)
GENERATOR = "ssmm derive (derive/emit/render.py)"


# stands for the content hash while the files are rendered (the hash is of the files)
CONTENT_PLACEHOLDER = "<content-hash>"


def input_hash(model: Model, sources: str | None = None) -> str:
    """The key of a model's generated set: the model file's bytes and the derivation's code
    (derive/emit/keys.py: syntax trees without docstrings, the templates); ``sources``:
    sources_hash() when the caller has it already."""
    sources = sources_hash() if sources is None else sources
    return hashlib.sha256(b"model\0" + model.path.read_bytes() + b"\0" + sources.encode()).hexdigest()


def sources_hash() -> str:
    """The key of the derivation's code, whatever the model (derive/emit/keys.py: derive/ but the
    paper check, by syntax tree without docstrings, and the templates)."""
    return keys.tree_hash(keys.derivation_files())


def _env() -> jinja2.Environment:
    return jinja2.Environment(loader=jinja2.FileSystemLoader([str(t) for t in TEMPLATES]), undefined=jinja2.StrictUndefined,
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
    guard = declaration(fn.name).guard
    return {"name": fn.name, "doc": fn.doc, "ops": fn.op_count(),
            "inputs": [{"name": n, "size": len(s)} for n, s in fn.inputs],
            "outputs": outputs, "body": body,
            # C: the compile guard of its declaration (derive/emit/registry.py)
            "derivative": guard in ("derivatives", "state_jacobian"), "implicit": guard == "implicit",
            "state_jacobian": guard == "state_jacobian"}


def describe(fn: Function, targets=None) -> dict:
    """A function's product: its data printed for each target (or the named ``targets``) and
    its signature for the documentation ("doc"): plain data, kept in the build's store."""
    out = {"name": fn.name, "doc": _describe(fn, NumPyPrinter, lambda n, i: "", code=False)}
    for t in (targets or TARGETS):
        source = TARGETS[t].spelled_from
        out[t] = _spelled(out[source[0]], source[1]) if source and source[0] in out else \
            _describe(fn, TARGETS[t].printer, TARGETS[t].read)
    return out


def _spelled(described: dict, spell) -> dict:
    """Another target's description of a function with its code spelled over (``spell``: text ->
    text; derive/emit/targets/base.py's ``spelled_from``)."""
    return {**described, "body": [(s, spell(e)) for s, e in described["body"]],
            "outputs": [{**o, "entries": [spell(e) for e in o["entries"]]} for o in described["outputs"]]}


def render_all(model: Model, functions: list, extra: dict[str, str] | None = None,
               targets=None, inputs: str | None = None) -> dict[str, str]:
    """Relative path -> file text, for every target (or the named ``targets``) and ``extra``
    files, with the manifest; each file's banner carries the content hash.  functions: the
    ``Function``s or their products (``describe``), in the registry's order; inputs: the key of
    what the set is made from, recorded in the manifest (``ssmm check`` compares it)."""
    products = [f if isinstance(f, dict) else describe(f, targets) for f in functions]
    digest = CONTENT_PLACEHOLDER
    env = _env()
    meta = {"name": model.name, "nq": model.nq, "nv": model.nv, "nb": len(model.bodies),
            "bodies": [b.name for b in model.bodies],
            "joints": [b.name for b in model.bodies[1:]],
            "ncontact": ncontact(build_tree(model)),
            # [parameters] runtime: name and baked-in default of each entry of `params`
            "runtime": [{"name": n, "default": repr(v)} for n, v in zip(model.runtime, model.runtime_defaults())]}
    sd = next((p["doc"] for p in products if p["name"] == "state_derivative"), None)
    if sd is not None:            # the simulator's state layout, as data (header #defines)
        nx = next(i["size"] for i in sd["inputs"] if i["name"] == "x")
        meta["state"] = {"nx": nx, "neffect": nx - model.nq - model.nv - 2 * meta["ncontact"]}
    else:
        meta["state"] = None
    files = {}
    for target in (TARGETS[t] for t in (targets or TARGETS)):
        fns = [p[target.name] for p in products]
        for role, (template, _) in target.outputs.items():
            tpl = env.get_template(template)
            text = tpl.render(model=meta, functions=fns, generator=GENERATOR, template=_where(tpl),
                              content_hash=digest)
            files[target.path(model.name, role)] = text
    tpl = env.get_template("docs/README.md.j2")
    files["README.md"] = tpl.render(model=meta, functions=[p["doc"] for p in products], generator=GENERATOR,
                                    template=_where(tpl), content_hash=digest)
    files.update(extra or {})
    content = content_hash(model, files)
    files = {p: t.replace(CONTENT_PLACEHOLDER, content) for p, t in files.items()}
    manifest = {"generator": GENERATOR, "model": model.name, "content_hash": content,
                "files": {p: hashlib.sha256(t.encode()).hexdigest() for p, t in sorted(files.items())}}
    if inputs is not None:
        manifest["inputs"] = inputs
    files[f"manifest_{model.name}.json"] = json.dumps(manifest, indent=2, sort_keys=True) + "\n"
    return files


def _where(template: jinja2.Template) -> str:
    """A template's file, relative to the checkout (what a generated file's banner names)."""
    return Path(template.filename).resolve().relative_to(ROOT).as_posix()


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


def manifest_inputs(out_dir: Path, model: Model) -> str | None:
    """The inputs key recorded in out_dir's manifest when every file matches it, else None."""
    manifest = verified_manifest(Path(out_dir) / f"manifest_{model.name}.json")
    inputs = manifest.get("inputs") if manifest else None
    return str(inputs) if inputs is not None else None


def manifest_content(out_dir: Path, model: Model) -> str | None:
    """The content hash of the set in out_dir when every file matches its manifest, else None."""
    manifest = verified_manifest(Path(out_dir) / f"manifest_{model.name}.json")
    content = manifest.get("content_hash") if manifest else None
    return str(content) if content is not None else None
