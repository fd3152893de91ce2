"""The NumPy target (runtime name ``numpy``, files under generated/python/): one module,
every function vectorised over a leading batch axis."""
from ..base import Target, last_axis
from .printer import NumPyPrinter

TARGET = Target("numpy", NumPyPrinter, last_axis, {"source": ("python/model.py.j2", "python/ssmm_{model}.py")})
