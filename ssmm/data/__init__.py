"""Closing the loop with measured data: measured logs (``logs``; other formats through
registered log sources, ``log_source``: the ROS 2 bag registers from ssmm/bag), the
residual of a model against a log (``residual``), identification of missing
effects from the library in derive/effects (``identify``), writing them into the
model file (``apply``), the report (``report``) and synthetic logs (``synth``)."""
from .errors import ApplyError, LogError  # noqa: F401
