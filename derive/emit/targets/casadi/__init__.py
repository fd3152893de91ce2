"""The CasADi target: one module building each function as a ``casadi.Function`` of SX symbols."""
from ..base import Target, indexed
from .printer import CasadiPrinter, from_numpy

TARGET = Target("casadi", CasadiPrinter, indexed,
                {"source": ("casadi/model.py.j2", "casadi/ssmm_{model}_casadi.py")},
                spelled_from=("numpy", from_numpy))
