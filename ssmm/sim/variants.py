"""Model variants: a model file with a few values overridden, regenerated into the cache.

``apply_overrides(text, {"parameters": {"payload": 500.0}, "contact": {"wheel_contact": "rim"}})``
rewrites the value of each key in its TOML section (the rest of the file,
comments included, is kept), and checks the result parses to the requested
values.  ``variant(model_path, overrides)`` returns the generated-code folder of
that variant: the built-in generated/ when nothing changes, otherwise
``$SSMM_CACHE/variants/<name>_<hash>/`` where the hash is of the generator's input
hash (the variant model text, derive/ sources, templates) and the set of functions and
targets rendered.  A missing or stale
folder is rendered into a temporary folder beside it and renamed into place,
so concurrent runs never see a half-written variant, and under a lock per folder, so
that they render it once (the others wait for it).  Rendering the simulator's set
(``subset=integrate.SIMULATOR``) takes about 5 s for the built-in 13-point model, ~19 s for
the 137-point one (it grows with the number of contact points; with the implicit step's
functions, ``integrate.SIMULATOR_IMPLICIT``, 6 s and 27 s); every function in every
target but the state Jacobian 14 s and 34 s.
"""
from __future__ import annotations

import hashlib
import os
import re
import shutil
import tempfile
import tomllib
from pathlib import Path

from derive.model import CONTACT_KEYS, DEFAULT_MODEL, RUNTIME_CONTACT, ModelError, load_model

from derive.validate import Fields

from ..backends import GENERATED, cache_dir
from ..cache import lock, notice
from ..transaction import write_atomic
from .errors import ScenarioError
from .integrate import simulator_set
from .models import load_tree

SECTIONS = ("parameters", "contact", "effects")
# read at run time by every simulation variant (simulation_variant, simulate.simulator_for;
# all but the built-in model file as it is, which is generated/): the values scenarios,
# sweeps, the NMPC's plant and synthetic logs override most, so that overriding one, another,
# several or none of them shares one rendering (the model file's values are their defaults)
SHARED_RUNTIME = ("damping", "friction", "payload")


def _toml_value(key: str, value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        return repr(value)
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, list) and all(isinstance(x, str) for x in value):   # parameters.runtime
        return "[" + ", ".join(_toml_value(key, x) for x in value) + "]"
    raise ScenarioError(f"model.{key}: expected a number, true/false or a string, got {value!r}")


def _section_span(lines: list[str], section: str) -> tuple[int, int]:
    """(index of the header line, index one past the section's last line); a table the
    file leaves out (all its keys at their defaults) is appended empty first."""
    start = None
    for i, line in enumerate(lines):
        s = line.strip()
        if start is None:
            if re.fullmatch(rf"\[\s*{re.escape(section)}\s*\](\s*#.*)?", s):
                start = i
        elif s.startswith("["):
            return start, i
    if start is None:
        if lines and not lines[-1].endswith("\n"):
            lines[-1] += "\n"
        lines += ["\n", f"[{section}]\n"]
        start = len(lines) - 1
    return start, len(lines)


def _same(current, value) -> bool:
    """An override that changes nothing: the same value of the same kind (a number for a
    number, true/false for true/false, the same string)."""
    if isinstance(current, bool) or isinstance(value, bool):
        return type(current) is type(value) and current == value
    if isinstance(current, (int, float)) and isinstance(value, (int, float)):
        return float(current) == float(value)
    return current is not None and type(current) is type(value) and current == value


def apply_overrides(text: str, overrides: dict) -> str:
    """The model file text with the given keys of [parameters] / [contact] replaced."""
    if not overrides:
        return text
    v = Fields(ScenarioError)
    v.table("model", overrides, expected="expected a table such as { parameters = { payload = 500.0 } }")
    doc = tomllib.loads(text)
    lines = text.splitlines(keepends=True)
    for section, values in overrides.items():
        if section == "effects":
            lines = _with_effects(v, lines, doc, values)
            continue
        v.known(f"model.{section}", section, SECTIONS, what="table")
        v.table(f"model.{section}", values, expected="expected a table of key = value")
        for key, value in values.items():
            where = f"model.{section}.{key}"
            if section == "parameters" and key == "runtime":
                pass                          # the names are checked when the variant loads
            elif section == "parameters":
                if key not in doc.get("parameters", {}):
                    v.fail(where, "no such parameter in the model file")
                v.number(where, value)
            else:
                v.known(where, key, CONTACT_KEYS)
            if _same(doc.get(section, {}).get(key), value):
                continue                      # the file's value already (1e7 = 1.0e7): no new variant
            start, end = _section_span(lines, section)
            new = f"{key} = {_toml_value(where, value)}"
            for i in range(start + 1, end):
                m = re.match(rf"(\s*){re.escape(key)}\s*=\s*(\"[^\"]*\"|'[^']*'|[^#\n]*?)(\s*#.*)?(\r?\n)?$",
                             lines[i])
                if m:
                    lines[i] = f"{m.group(1)}{new}{m.group(3) or ''}{m.group(4) or ''}"
                    break
            else:
                lines.insert(start + 1, new + "\n")
    out = "".join(lines)
    try:
        got = tomllib.loads(out)
    except tomllib.TOMLDecodeError as exc:   # pragma: no cover - guarded by the rewrite above
        raise ScenarioError(f"model: overrides made the model file invalid TOML: {exc}") from None
    for section, values in overrides.items():
        for key, value in values.items():
            if got.get(section, {}).get(key) != value:
                raise ScenarioError(f"model.{section}.{key}: could not be set in the model file")
    return out


def _with_effects(v: Fields, lines: list[str], doc: dict, values) -> list[str]:
    """The file's lines with an [effects.<id>] table appended for each effect (one the file
    does not declare already); the values are checked when the variant is loaded."""
    v.table("model.effects", values, expected="expected a table of [effects.<id>] tables")
    lines = list(lines)
    if lines and not lines[-1].endswith("\n"):
        lines[-1] += "\n"
    for eid, table in values.items():
        where = f"model.effects.{eid}"
        if eid in doc.get("effects", {}):
            v.fail(where, "the model file declares this effect already")
        v.table(where, table, expected="expected a table of parameter values")
        lines += ["\n", f"[effects.{eid}]\n"] + [f"{k} = {_toml_value(f'{where}.{k}', v)}\n" for k, v in table.items()]
    return lines


def variant_key(text: str) -> str:
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def variant(model_path: Path | str | None = None, overrides: dict | None = None,
            progress=None, subset: tuple | None = None) -> tuple[Path, str, Path]:
    """(generated folder, model name, model file) of the model file with overrides applied.

    The built-in model without overrides is generated/ itself (kept fresh by
    ``make check``); anything else is rendered into the cache on first use: every function
    in every target, or a subset = (functions, targets) of them (None: all): what its user
    calls, e.g. the simulator's (integrate.SIMULATOR: about half to two thirds of the time, 2 of the 3
    targets) or the NMPC's (controller.CONTROLLER: the control model, ~40 %)."""
    model_path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    src, changed = variant_source(model_path, overrides)
    if not changed and model_path.resolve() == DEFAULT_MODEL.resolve():
        return GENERATED, load_tree(model_path)[0].name, model_path
    from .. import io             # lazy: the emitter (Jinja2, the paper check) only for a variant
    root = cache_dir() / "variants"
    model = load_tree(src)[0]
    only, targets = subset or (None, None)
    digest = io.subset_source(model, only, targets)     # no state Jacobian in either set
    out = root / f"{model.name}_{variant_key(digest)}"     # one folder per set (the subset's mark included)
    if io.fresh(out, model, digest):
        return out, model.name, src
    with lock(out):               # one renderer at a time: a concurrent run waits, then finds it
        return _render(model, src, out, digest, only, targets, progress)


def _render(model, src: Path, out: Path, digest: str, only, targets, progress) -> tuple[Path, str, Path]:
    """variant's rendering of a missing or stale folder (its lock held)."""
    from .. import io             # lazy: the emitter (Jinja2, the paper check) only for a variant
    root = out.parent
    if io.fresh(out, model, digest):                 # rendered by another process meanwhile
        return out, model.name, src
    if out.exists():
        notice(f"model variant {out.name}", "its files differ from its manifest")
    if progress:
        progress(f"rendering model variant {src.name} into {out} (first use; ~30 s or more)")
    root.mkdir(parents=True, exist_ok=True)        # a model file of its own needs no overrides folder
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=root))
    try:
        io.regenerate(model, tmp, force=True, state_jacobian=False, only=only, targets=targets)
        os.chmod(tmp, 0o755)
        if out.exists():          # stale (or a concurrent run finished first)
            if io.fresh(out, model, digest):
                return out, model.name, src
            shutil.rmtree(out, ignore_errors=True)
        try:
            os.replace(tmp, out)
        except OSError:           # another process renamed its copy first
            if not io.fresh(out, model, digest):
                raise
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return out, model.name, src


def runtime_variant(model_path: Path | str | None, overrides: dict | None, names: list[str],
                    progress=None, subset: tuple | None = None) -> tuple[Path, str, Path, list[float]]:
    """(generated folder, model name, model file, params) for the model file with overrides,
    where the parameters ``names`` (and contact constants friction, damping, stiffness) are
    run-time inputs: the code is the variant with ``[parameters] runtime = names`` and
    those keys at the file's values (one rendering for every value of them: sweeps), the
    model file holds every override (validated: simulator, plots), params their values;
    subset: (functions, targets) to render (``variant``)."""
    names = list(names)
    if not names:
        return (*variant(model_path, overrides, progress, subset), [])
    model_path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    src, _ = variant_source(model_path, overrides)          # the overrides checked first (one line each)
    code = {sec: {k: v for k, v in vals.items() if not (sec in ("parameters", "contact") and k in names)}
            for sec, vals in (overrides or {}).items()}
    code.setdefault("parameters", {})["runtime"] = names
    gen, name, _ = variant(model_path, code, progress, subset)
    model = load_tree(src)[0]
    return gen, name, src, [model.value_of(n) for n in names]


def shared_runtime(model_path: Path | str | None, names, overrides: dict | None = None) -> list[str]:
    """The run-time set of a simulation variant: ``names`` with SHARED_RUNTIME added (those the
    model has), sorted, so that it depends on which values are overridden only beyond the
    shared ones: every simulation of a model file (another payload, tyre damping or friction,
    or none) shares one rendering.  None for the built-in model file without overrides: that
    is generated/ itself, the values baked in."""
    model_path = Path(model_path) if model_path is not None else DEFAULT_MODEL
    if not names and model_path.resolve() == DEFAULT_MODEL.resolve():
        text = model_path.read_text(encoding="utf-8")
        if apply_overrides(text, overrides or {}) == text:
            return []
    model = load_tree(model_path)[0]
    known = set(model.values()) | set(RUNTIME_CONTACT)
    return sorted(set(names) | {n for n in SHARED_RUNTIME if n in known})


def numeric_names(overrides: dict | None) -> list[str]:
    """The names of the numeric model values among overrides: [parameters] keys and the
    contact constants friction, damping, stiffness (sorted; a structural change such as
    wheel_contact or an [effects] table is not one)."""
    over = overrides or {}
    names = [k for k in over.get("parameters", {}) if k != "runtime"]
    names += [k for k in over.get("contact", {}) if k in RUNTIME_CONTACT]
    return sorted(set(names))


def simulation_variant(model_path: Path | str | None, overrides: dict | None,
                       progress=None, method: str = "euler") -> tuple[Path, str, Path]:
    """(generated folder, model name, model file) for simulating the model file with
    overrides: the numeric overrides are run-time parameters of the code (so another
    payload or tyre damping renders nothing new), the model file holds their values;
    ``Simulator(generated, name, model file, method=method)`` passes them (simulate.py)."""
    return runtime_variant(model_path, overrides, shared_runtime(model_path, numeric_names(overrides), overrides),
                           progress, subset=simulator_set(method))[:3]


def variant_source(model_path: Path, overrides: dict | None) -> tuple[Path, bool]:
    """(model file, changed): the model file with overrides applied, validated and written
    into the cache (the file itself when nothing changes)."""
    if not model_path.is_file():
        raise ScenarioError(f"--model: no such model file: {model_path}")
    text = model_path.read_text(encoding="utf-8")
    new = apply_overrides(text, overrides or {})
    if new == text:
        return model_path, False
    root = cache_dir() / "variants"
    src_dir = root / "models"
    src_dir.mkdir(parents=True, exist_ok=True)
    src = src_dir / f"{model_path.stem}_{variant_key(new)}.toml"
    if not src.is_file() or src.read_text(encoding="utf-8") != new:
        fd, tmp = tempfile.mkstemp(prefix=f".{src.stem}.", suffix=".toml", dir=src_dir)
        os.close(fd)
        try:                      # validated before it enters the cache (no invalid file left there)
            Path(tmp).write_text(new, encoding="utf-8")
            load_model(tmp)
        except ModelError as exc:
            raise ScenarioError(f"model: the overridden model is invalid: "
                                f"{str(exc).replace(tmp, f'{model_path} with the [model] overrides')}") from None
        finally:
            if os.path.exists(tmp):
                os.unlink(tmp)
        write_atomic(src, new)
    try:
        load_tree(src)
    except ModelError as exc:
        raise ScenarioError(f"model: the overridden model is invalid: "
                            f"{str(exc).replace(str(src), f'{model_path} with the [model] overrides')}") from None
    return src, True
