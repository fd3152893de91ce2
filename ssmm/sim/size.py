"""The size of a simulation before it starts (ssmm/limits.py): integration steps in all
and per control period, log rows and the memory they take.  Each refusal is one line
naming where the number came from (``--duration``, ``--dt`` or the scenario file's
field), its value and the estimate."""
from __future__ import annotations

from .. import limits
from .errors import ScenarioError

ROW_COPIES = 4        # the C loop's rows, the stacked table, the CSV's columns, the text


def check(scn, model, duration: float | None = None, dt: float | None = None) -> None:
    """Refuse a run of ``scn`` (with --duration/--dt when given) on ``model`` whose size
    is above a limit, or whose log would have no row after t = 0."""
    dur = scn.duration if duration is None else duration
    step = scn.dt if dt is None else dt
    d_src = "--duration" if duration is not None else f"{scn.path}: duration"
    t_src = "--dt" if dt is not None else f"{scn.path}: dt"
    settle = float(scn.initial.get("settle", 0.5))
    limits.check("steps_per_period", f"{t_src}: {step:g} s",
                 scn.control_period / step, f"integration steps per control period ({scn.control_period:g} s; "
                 "the loop can stop only between periods)")
    limits.check("steps", f"{d_src}: {dur:g} s (dt {step:g} s)",
                 (dur + settle) / step, "integration steps" + (f" ({settle:g} s of settling included)" if settle else ""))
    if dur * scn.log_rate < 1 - 1e-9:
        raise ScenarioError(f"{scn.path}: log_rate: {scn.log_rate:g} Hz is one row every {1 / scn.log_rate:g} s, "
                            f"longer than the run ({d_src.split(': ')[-1]} {dur:g} s): the log would hold t = 0 only")
    rows = dur * scn.log_rate + 2
    width = 4 * model.nv + len(model.bodies)
    limits.check("memory", f"{d_src}: {dur:g} s (log_rate {scn.log_rate:g} Hz)",
                 rows * width * 8 * ROW_COPIES, f"of log in memory ({limits.size(rows)} rows)", shown=limits.nbytes)
