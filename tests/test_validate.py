"""derive/validate.py: one set of field checks and messages for every input, raising the
caller's InputError subclass with one line '<source>: <field>: <message>'; and the effect
registry that the [effects] checks read."""
from __future__ import annotations

import math
from pathlib import Path

import pytest

from derive import effects as fx
from ssmm.data import effects as identified
from derive.errors import InputError
from derive.validate import Fields, join


class SomeError(InputError):
    pass


F = Fields(SomeError, "in.toml")


def message(check, *args, **kw) -> str:
    with pytest.raises(SomeError) as exc:
        check(*args, **kw)
    assert "\n" not in str(exc.value)
    return str(exc.value)


def test_the_error_is_the_callers_and_names_source_and_field():
    assert message(F.fail, "a.b", "bad") == "in.toml: a.b: bad"
    assert message(Fields(SomeError).fail, "model.x", "bad") == "model.x: bad"        # no source
    assert join("", "k") == "k" and join("body[0] (base)", "mass") == "body[0] (base).mass"


def test_tables_and_keys():
    assert F.table("contact", {"friction": 1}, {"friction", "damping"}) == {"friction": 1}
    assert message(F.table, "contact", [1]) == "in.toml: contact: expected a table"
    assert message(F.table, "contact", {"fricton": 1}, {"friction", "damping"}) == (
        "in.toml: contact.fricton: unknown key (did you mean 'friction'?) (allowed: damping, friction)")
    assert message(F.table, "", {"zzz": 1}, {"name"}) == "in.toml: zzz: unknown key (allowed: name)"
    assert message(F.table, "payload", {"mass": 1}, {"mass", "body"}, {"mass", "body"}) == (
        "in.toml: payload.body: missing key")
    assert message(F.known, "effects.x", "x", ["a_b", "c"], what="effect", label="known") == (
        "in.toml: effects.x: unknown effect (known: a_b, c)")            # listed in the given order


def test_numbers():
    assert F.number("m", 3) == 3.0 and isinstance(F.number("m", 3), float)
    for bad in (True, "3", None, [3]):
        assert message(F.number, "m", bad) == f"in.toml: m: expected a number, got {bad!r}"
    assert message(F.number, "m", math.inf) == "in.toml: m: must be finite, got inf"
    assert message(F.number, "m", 10 ** 400).startswith("in.toml: m: must be finite, got 1000")
    assert message(F.number, "m", 0.0, positive=True) == "in.toml: m: must be positive, got 0"
    assert message(F.number, "m", -1.5, lo=0) == "in.toml: m: must be >= 0, got -1.5"
    assert message(F.number, "dt", 0.3, lo=0.005, hi=0.2, unit="s") == "in.toml: dt: must be in [0.005, 0.2] s, got 0.3"
    assert message(F.number, "f", 0.9, lo=0, hi=0.5, unit="-", bounds="the physical bounds") == (
        "in.toml: f: 0.9 - is outside the physical bounds [0, 0.5] -")
    assert message(F.number, "c", "x", unit="m^2") == "in.toml: c: expected a number [m^2], got 'x'"
    assert F.number("g", 0.5, lo=0, hi=1) == 0.5 and F.number("g", 0, lo=0, hi=1) == 0.0


def test_integers_booleans_strings_choices_lists():
    assert F.integer("n", 32, lo=3) == 32
    assert message(F.integer, "n", 2.0) == "in.toml: n: expected an integer, got 2.0"
    assert message(F.integer, "n", True) == "in.toml: n: expected an integer, got True"
    assert message(F.integer, "n", 2, lo=3) == "in.toml: n: must be an integer >= 3, got 2"
    assert message(F.integer, "n", 300, lo=2, hi=200) == "in.toml: n: must be an integer in [2, 200], got 300"
    assert F.boolean("b", False) is False
    assert message(F.boolean, "b", 1) == "in.toml: b: expected true or false, got 1"
    assert F.string("s", "x") == "x" and message(F.string, "s", 1) == "in.toml: s: expected a string, got 1"
    assert F.choice("m", "rk4", ("euler", "rk4")) == "rk4"
    assert message(F.choice, "m", "rk5", ("euler", "rk4")) == "in.toml: m: must be one of euler, rk4, got 'rk5'"
    assert F.numbers("g", [0, 0, -9.81], 3) == (0.0, 0.0, -9.81)
    assert message(F.numbers, "g", [0, 0], 3) == "in.toml: g: expected a list of 3 numbers, got [0, 0]"
    assert message(F.numbers, "t", []) == "in.toml: t: expected a non-empty list of numbers, got []"
    assert message(F.numbers, "g", [0, "x", 1], 3) == "in.toml: g[1]: expected a number, got 'x'"


def test_every_effect_module_registers_once_under_its_id():
    here = Path(fx.__file__).parent
    modules = sorted(p.stem for p in here.glob("*.py") if p.stem not in ("__init__", "base"))
    assert sorted(fx.LIBRARY) == modules and len(set(fx.LIBRARY)) == len(fx.LIBRARY)
    assert list(fx.EFFECTS) == list(fx.LIBRARY)                  # id == module name, library order
    # the identification half of each, under the same ids, then the machine effects the rigid tree
    # has no term for and the sensor effects (runtime only)
    runtime = Path(identified.__file__).parent
    assert sorted(p.stem for p in runtime.glob("*.py") if p.stem not in ("__init__", "base")) == \
        sorted(fx.LIBRARY + fx.RUNTIME + fx.SENSORS)
    assert list(identified.EFFECTS) == list(fx.LIBRARY + fx.RUNTIME + fx.SENSORS)
    assert not (set(fx.SENSORS) | set(fx.RUNTIME)) & set(fx.EFFECTS)
    assert {e.id for e in fx.EFFECTS.values() if e.has_force()} == {"rolling_resistance", "arm_viscous_friction", "arm_coulomb_friction",
                                         "aero_drag", "turning_resistance"}


def test_effects_table_checks_through_the_callers_fields():
    fields = Fields(SomeError, "m.toml")
    assert fx.validate({"payload": {"mass": 100}}, fields) == {"payload": {"mass": 100.0}}
    assert message(fx.validate, {"paylod": {"mass": 1}}, fields).startswith(
        "m.toml: effects.paylod: unknown effect (did you mean 'payload'?) (known: rolling_resistance, ")
    assert message(fx.validate, {"payload": {"mas": 1}}, fields) == (
        "m.toml: effects.payload.mas: unknown parameter (did you mean 'mass'?) (allowed: mass)")
