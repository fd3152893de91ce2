"""The compiler flags of the host's instruction set for the NMPC's compiled shooting step.

``-march=native`` lets the compiler use every instruction the host has (wider vector
registers, more of them): the same arithmetic — C99 mode contracts no multiply-add into a
fused one and nothing is reassociated, so the results are the same numbers — in fewer
instructions.  Code built so may not run on another CPU, so the flags also carry the host's
identity as a macro that no code reads (``SSMM_HOST_CPU``): it enters the cache keys of the
objects and the library (ssmm/backends/compile.py), and a cache shared with a different CPU
builds its own.  ``SSMM_MPC_NATIVE=0``, or a compiler that refuses ``-march=native``: none.
"""
from __future__ import annotations

import functools
import hashlib
import os
import platform
import subprocess
from pathlib import Path

from ..backends.compile import _compiler


@functools.lru_cache(maxsize=1)
def cpu_identity() -> str:
    """A digest of the host CPU's model and feature flags (/proc/cpuinfo's first processor; else
    the platform's processor and machine names)."""
    info = Path("/proc/cpuinfo")
    text = ""
    if info.is_file():
        first = info.read_text(errors="replace").split("\n\n")[0]
        text = "\n".join(ln for ln in first.splitlines()
                         if ln.split(":")[0].strip() in ("vendor_id", "model name", "flags", "Features", "CPU part"))
    text = text or f"{platform.processor()}/{platform.machine()}"
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@functools.lru_cache(maxsize=4)
def _native_ok(compiler: tuple) -> bool:
    try:
        return subprocess.run([*compiler, "-march=native", "-E", "-x", "c", os.devnull],
                              capture_output=True).returncode == 0
    except OSError:
        return False


def host_flags() -> tuple:
    """("-march=native", "-DSSMM_HOST_CPU=<digest>"), or () (the module docstring)."""
    if os.environ.get("SSMM_MPC_NATIVE", "1") == "0":
        return ()
    compiler, _ = _compiler()
    if not _native_ok(tuple(compiler)):
        return ()
    return ("-march=native", f"-DSSMM_HOST_CPU={cpu_identity()}")
