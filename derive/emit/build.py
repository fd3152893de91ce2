"""The build graph: one product per generated function, keyed by the content it is made from.

A primal function's key is its program as the builder recorded it (the tape's assignments
and the outputs, as text), its declaration, its CSE policy, the targets and the emitter's code
(derive/emit/keys.py); a derivative's key is its program's key and its own declaration.  Only
the builders run for every function (cheap: they record, they do not simplify); CSE, the
derivative sweeps and the printing (the cost) run only for the products not in the store, so
an edit re-derives only the functions whose program it changes (a mass edit leaves the contact
law's functions alone; a refactor that records the same programs re-derives nothing).

The missing products are made on every core (``jobs``): one task per program and the
derivatives taken of it, in forked workers that inherit the recorded tapes.  The store is a
folder the caller owns (the runtime's cache; None: no store), written atomically.
"""
from __future__ import annotations

import json
import multiprocessing
import os
import tempfile
import threading
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np
import symengine as se

from . import derivatives as dv, keys, registry as reg
from .functions import BUILDERS, SHARED_TAPE, _Context, _shape
from .graph import Tape, finish
from .render import describe

# the programs recorded in the parent, read by forked workers (fork shares them copy-on-write)
_JOBS: dict = {}


def _form(e) -> str:
    """e as text in SymEngine's own order of its arguments (its str() sorts them: two equal
    expressions built in different orders print alike, yet CSE and the sweeps walk them in their
    own order, so the key must see it)."""
    if e.is_Atom:
        return str(e)
    name = e.get_name() if hasattr(e, "get_name") else type(e).__name__
    return f"{name}({','.join(_form(a) for a in e.args)})"


def _program_text(inputs, outs, tape) -> str:
    lines = [f"in {n}: {' '.join(str(s) for s in syms)}" for n, syms in inputs]
    lines += [f"{s} = {_form(e)}" for s, e in tape.assignments]
    for n, shape, r in outs:
        flat = np.asarray(r, dtype=object).ravel()
        lines.append(f"out {n} {shape}: " + " ; ".join(_form(se.sympify(e)) for e in flat))
    return "\n".join(lines)


def _policy(d, cse: bool, npts: int) -> bool:
    return cse and (d.cse is True or (d.cse is not False and npts <= d.cse))


def _make(task) -> list[dict]:
    """Finish one program and derive what is taken of it; their products (``describe``)."""
    job = _JOBS[task]
    out, fn = [], None
    for d, want, targets in job["decls"]:
        if d.of is None:
            fn = finish(d.name, d.doc, job["inputs"], job["outs"], job["tape"], cse=job["policy"][d.name])
            f = fn
        elif d.name == "forward_dynamics_derivatives":     # dense blocks, q in the tangent space
            f = dv.forward_dynamics_derivatives(fn, cse=job["policy"][d.name])
        else:
            f = dv.sparse_jacobian(fn, d.name, list(d.differentiate), list(d.wrt), d.doc, primal=d.primal,
                                   forward=d.sweep == "forward", cse=job["policy"][d.name])
        if want:
            out.append(describe(f, targets))
    return out


class Store:
    """Products by key in a folder (JSON, one file each)."""

    def __init__(self, root: Path | None):
        self.root = Path(root) if root is not None else None

    def get(self, key: str):
        if self.root is None:
            return None
        try:
            return json.loads((self.root / f"{key}.json").read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None

    def put(self, key: str, product: dict) -> None:
        if self.root is None:
            return
        try:
            self.root.mkdir(parents=True, exist_ok=True)
            fd, tmp = tempfile.mkstemp(dir=self.root, prefix=f".{key}.")
            with os.fdopen(fd, "w", encoding="utf-8") as f:
                f.write(json.dumps(product))      # (json.dump to a file encodes in Python, dumps in C)
            os.replace(tmp, self.root / f"{key}.json")
        except OSError:
            pass                          # an unwritable store only costs a derivation next time


def products(model, targets=None, store: Path | None = None, state_jacobian: bool = True, only=None,
             cse: bool = True, jobs: int | None = None, stats: dict | None = None) -> list[dict]:
    """The products of the model's emitted functions (or ``only`` those), in the registry's
    order, for ``targets`` (None: all); stats (a dict) receives the names derived and reused."""
    targets = tuple(targets or ("c", "numpy", "casadi"))
    wanted = (lambda name: True) if only is None else set(only).__contains__
    needed = (lambda name: True) if only is None else reg.needed(only).__contains__
    st = Store(store)
    c = _Context(model)
    sizes = c.sizes()
    par = [("params", c.params)] if c.params is not None else []
    emitter = keys.tree_hash(keys.emitter_files())
    tapes, programs, keyed, found, order = {}, {}, {}, {}, []
    for d in reg.FUNCTIONS:
        if not needed(d.name) or not c.has(d, state_jacobian):
            continue
        if d.of is not None and d.of not in programs:
            continue
        policy = _policy(d, cse, c.npts)
        if d.of is None:
            inputs = [(n, c.input(d, n)) for n, _ in d.inputs] + (par if d.full_model else [])
            tape = tapes.setdefault(SHARED_TAPE[d.name], Tape()) if d.name in SHARED_TAPE else Tape()
            results = BUILDERS[d.builder](c, tape)
            outs = [(n, _shape(shape, sizes), r) for (n, shape), r in zip(d.outputs, results)]
            programs[d.name] = {"inputs": inputs, "outs": outs, "tape": tape}
            text = _program_text(inputs, outs, tape)
            key = keys.digest("program", emitter, d.key(), policy, targets, text)
        else:
            key = keys.digest("derivative", emitter, d.key(), policy, targets, keyed[d.of])
        keyed[d.name] = key
        if d.emitted and wanted(d.name):
            order.append(d.name)
            hit = st.get(key)
            if hit is not None:
                found[d.name] = hit
    # one task per program with a missing product among itself and what is taken of it
    tasks = {}
    for d in reg.FUNCTIONS:
        if d.name not in keyed:
            continue
        base = d.of or d.name
        miss = d.name in order and d.name not in found
        entry = tasks.setdefault(base, {"decls": [], "miss": False})
        entry["decls"].append((d, miss, targets))
        entry["miss"] |= miss
    todo = []
    for base, entry in tasks.items():
        if not entry["miss"]:
            continue
        p = programs[base]
        _JOBS[base] = {"decls": entry["decls"], "inputs": p["inputs"], "outs": p["outs"], "tape": p["tape"],
                       "policy": {d.name: _policy(d, cse, c.npts) for d, _, _ in entry["decls"]}}
        # finish the program itself when only a derivative is missing (the derivative needs it)
        todo.append(base)
    # the largest programs first (the pool then packs the rest around them)
    todo.sort(key=lambda b: -len(programs[b]["tape"].assignments) * (1 + 4 * any(
        d.of for d, _, _ in tasks[b]["decls"])))
    jobs = jobs if jobs is not None else (os.cpu_count() or 1)
    # fork only from a single-threaded process (a thread holding a lock at the fork would hold
    # it in the child forever: e.g. inside a Dask worker)
    forkable = "fork" in multiprocessing.get_all_start_methods() and threading.active_count() == 1
    try:
        if jobs > 1 and len(todo) > 1 and forkable:
            with ProcessPoolExecutor(min(jobs, len(todo)), mp_context=multiprocessing.get_context("fork")) as pool:
                made = dict(zip(todo, pool.map(_make, todo)))
        else:
            made = {b: _make(b) for b in todo}
    finally:
        for b in todo:
            _JOBS.pop(b, None)
    for b in todo:
        for prod in made[b]:
            found[prod["name"]] = prod
            st.put(keyed[prod["name"]], prod)
    if stats is not None:
        stats["derived"] = sorted(n for b in todo for n in (p["name"] for p in made[b]))
        stats["reused"] = sorted(n for n in order if n not in stats["derived"])
    return [found[n] for n in order]
