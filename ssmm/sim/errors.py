"""Exceptions of the simulator (kept free of heavy imports: ssmm/cli.py imports them)."""
from __future__ import annotations

from derive.errors import InputError


class ScenarioError(InputError):
    """Bad simulator input (scenario file, option, torque table): one line naming
    the field; ``ssmm`` prints it and exits with status 2."""


class SimulationDiverged(RuntimeError):
    """A run stopped because the state left the valid range (not finite, or a
    contact point deeper than the penetration limit).  ``time`` is the simulated
    time, ``quantity`` names the offending quantity; ``log_path`` the log kept
    up to that point (when one was written)."""

    def __init__(self, message: str, time: float, quantity: str, log_path=None):
        super().__init__(message)
        self.time, self.quantity, self.log_path = time, quantity, log_path
