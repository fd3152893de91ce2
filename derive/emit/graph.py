"""Expression graphs: a straight-line program per generated function.

The derivation runs the scalar-generic algorithms on SymEngine symbols with a
``Tape`` as the ``let`` hook: every non-trivial intermediate gets a name, so no
expression swells.  ``finish`` then removes dead code, runs SymEngine's common
subexpression elimination over the whole program and orders it topologically —
deterministically (names and order never depend on Python's string hashing: SymEngine
hashes and orders its terms itself, and every set walked here is sorted).

SymEngine (C++, the engine SymForce uses) stands in for SymPy: the same expression trees
(Add, Mul, Pow, functions), built and rewritten without SymPy's assumption queries.
Anything else (a SymPy expression from the model file, a float) is converted on entry
(``se.sympify``).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import symengine as se


def symbol(name: str) -> se.Symbol:
    """The symbol of an input entry or an intermediate (SymEngine's: no assumptions)."""
    return se.Symbol(name)


def substitute(e, mapping: dict):
    """e with its symbols that are keys of mapping replaced (xreplace with just those: SymEngine
    converts the whole dict on every call, which for a program's renaming is quadratic)."""
    sub = {x: mapping[x] for x in e.free_symbols if x in mapping}
    return e.xreplace(sub) if sub else e


def by_name(symbols) -> list:
    """Symbols in name order (a set's order is its hashes')."""
    return sorted(symbols, key=lambda s: s.name)


class Tape:
    """Names intermediate results: ``let(x)`` returns a symbol standing for x."""

    def __init__(self, prefix: str = "t"):
        self.prefix = prefix
        self.assignments: list[tuple[se.Symbol, se.Basic]] = []
        self._seen: dict[se.Basic, se.Symbol] = {}

    def _scalar(self, x):
        x = se.sympify(x)
        # 1.0*x from products with float identity blocks: make integral floats exact
        ints = _integral_floats(x)
        if ints:
            x = x.xreplace(ints)
        if x.is_Atom or (x.is_Mul and len(x.args) == 2 and x.args[0].is_Number and x.args[1].is_Atom):
            return x
        s = self._seen.get(x)
        if s is None:
            s = symbol(f"{self.prefix}{len(self.assignments)}")
            self.assignments.append((s, x))
            self._seen[x] = s
        return s

    def __call__(self, x):
        if isinstance(x, np.ndarray):
            if x.dtype != object:
                return x
            out = np.empty(x.shape, dtype=object)
            for idx in np.ndindex(x.shape):
                out[idx] = self._scalar(x[idx])
            return out
        if isinstance(x, (list, tuple)):
            return type(x)(self(e) for e in x)
        return self._scalar(x)


def _integral_floats(x) -> dict:
    """{f: Integer(f)} for the floats f of x with an integral value (one walk of the tree:
    SymEngine's atoms() recurses through Python wrappers of every node and builds a set at each)."""
    if x.is_Atom:
        return {x: se.Integer(int(float(x)))} if x.is_Float and float(x).is_integer() else {}
    out, stack = {}, list(x.args)
    while stack:
        a = stack.pop()
        if not a.is_Atom:
            stack.extend(a.args)
        elif type(a) is se.RealDouble and a not in out and float(a).is_integer():
            out[a] = se.Integer(int(float(a)))
    return out


@dataclass(frozen=True)
class Function:
    """A generated function: named inputs and outputs, and a straight-line body."""
    name: str
    doc: str
    inputs: tuple          # ((name, (Symbol, ...)), ...)
    outputs: tuple         # ((name, shape, (Expr, ...)), ...) row-major
    body: tuple            # ((Symbol, Expr), ...) in evaluation order
    patterns: tuple = ()   # ((output, nrows, ncols, colptr, rowind), ...): outputs holding the
                           # structural non-zeros of a sparse matrix in CSC order

    def op_count(self) -> int:
        """Arithmetic operations and function calls of the straight-line body."""
        if "_ops" not in self.__dict__:
            exprs = [e for _, e in self.body] + [e for _, _, es in self.outputs for e in es]
            object.__setattr__(self, "_ops", sum(_ops(e) for e in exprs))
        return self.__dict__["_ops"]


def _ops(e) -> int:
    """Operation count of one expression (n-ary Add/Mul count n-1; a negation or
    an integer power counts as a multiplication)."""
    n, stack = 0, [e]
    while stack:
        node = stack.pop()
        if node.is_Atom:
            continue
        args = node.args
        n += len(args) - 1 if node.is_Add or node.is_Mul else 1
        stack.extend(args)
    return n


def finish(name: str, doc: str, inputs, outputs, tape: Tape, cse: bool = True, patterns=(),
           rename: bool = True) -> Function:
    """Dead-code elimination, CSE and topological ordering of a tape.  rename=False
    keeps the tape's own names (already in evaluation order): renaming rebuilds
    every expression, which is most of the time for very long programs."""
    defs = dict(tape.assignments)
    order = {s: i for i, (s, _) in enumerate(tape.assignments)}
    out_exprs = [se.sympify(e) for _, _, es in outputs for e in np.asarray(es, dtype=object).ravel()]
    # dead-code elimination: keep what the outputs need
    live, stack = set(), [s for e in out_exprs for s in e.free_symbols if s in defs]
    while stack:
        s = stack.pop()
        if s in live:
            continue
        live.add(s)
        stack.extend(x for x in defs[s].free_symbols if x in defs and x not in live)
    kept = sorted(live, key=order.__getitem__)
    body = [(s, defs[s]) for s in kept]
    if cse:
        exprs = [e for _, e in body] + out_exprs
        repl, reduced = se.cse(exprs)             # its names x0, x1, ...: no tape or input uses them
        body = _toposort(list(repl) + [(s, e) for (s, _), e in zip(body, reduced[:len(body)])])
        out_exprs = reduced[len(kept):]
    # forward aliases (x = y, x = 3.0) instead of naming them
    alias, kept_body = {}, []
    for s, e in body:
        e = substitute(e, alias)
        if e.is_Symbol or e.is_Number:
            alias[s] = e
        else:
            kept_body.append((s, e))
    out_exprs = [substitute(e, alias) for e in out_exprs]
    # what CSE left unused (a common part of expressions it then folded away)
    need = {x for e in out_exprs for x in e.free_symbols}
    for s, e in reversed(kept_body):
        if s in need:
            need |= e.free_symbols
    kept_body = [(s, e) for s, e in kept_body if s in need]
    # rename in evaluation order, so names read x0, x1, ... down the function
    if rename:
        names = {s: symbol(f"x{i}") for i, (s, _) in enumerate(kept_body)}
        body = tuple((names[s], substitute(e, names)) for s, e in kept_body)
        it = iter(substitute(e, names) for e in out_exprs)
    else:
        body, it = tuple(kept_body), iter(out_exprs)
    outs = tuple((n, tuple(shape), tuple(next(it) for _ in range(int(np.prod(shape)))))
                 for n, shape, _ in outputs)
    ins = tuple((n, tuple(np.asarray(syms, dtype=object).ravel())) for n, syms in inputs)
    return Function(name, doc, ins, outs, body, tuple(patterns))


def _toposort(assignments):
    """Order assignments so that each comes after what it uses (stable)."""
    defs = {s: e for s, e in assignments}
    rank = {s: i for i, (s, _) in enumerate(assignments)}
    done, out = set(), []
    for s0, _ in assignments:
        stack = [(s0, False)]
        while stack:
            s, expanded = stack.pop()
            if s in done:
                continue
            if expanded:
                done.add(s)
                out.append((s, defs[s]))
                continue
            stack.append((s, True))
            deps = sorted((x for x in defs[s].free_symbols if x in defs and x not in done),
                          key=rank.__getitem__, reverse=True)
            stack.extend((d, False) for d in deps)
    return out
