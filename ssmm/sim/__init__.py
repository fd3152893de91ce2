"""The simulator: fixed-step C integration of the generated model with its ground
contact, scenarios, logs and plots.

* ``variants``  — model variants (payload, wheel contact kind, points per wheel)
  regenerated into the cache;
* ``integrate`` — the C hot loop (integrator.c) and its ctypes face, and a
  ``scipy.integrate.solve_ivp`` route for checking;
* ``scenario``  — scenario files (scenarios/*.toml) and their validation;
* ``simulate``  — running a scenario (``Simulator``, ``run_scenario``);
* ``cli``       — the ``ssmm simulate`` command and the demo's simulation (log, plots, view);
* ``log``, ``plots`` — CSV log in the measured-log schema, PNG figures.

Errors: ``ScenarioError`` (bad input, one line, exit 2) and
``SimulationDiverged`` (a run stopped; the log is kept).
"""
from .errors import ScenarioError, SimulationDiverged

__all__ = ["ScenarioError", "SimulationDiverged"]
