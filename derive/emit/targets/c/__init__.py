"""The C99 target: a header (signatures, sizes and sparsity patterns as #defines) and a source
whose functions compile one by one (``SSMM_ONE_<FUNCTION>``: ssmm/backends/compile.py)."""
from ..base import Target, indexed
from .printer import CPrinter

TARGET = Target("c", CPrinter, indexed, {"header": ("c/model.h.j2", "c/ssmm_{model}.h"),
                                         "source": ("c/model.c.j2", "c/ssmm_{model}.c")})
