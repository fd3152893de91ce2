"""Closing the loop with measured data: measured logs (``logs``; other formats through
registered log sources, ``log_source``: the ROS 2 bag registers from ssmm/bag), the
residual of a model against a log (``residual``), identification of missing
effects from the library (``identify``; ssmm/data/effects: what identification knows of each
effect of derive/effects, and the sensor effects), writing them into the
model file (``apply``), the report (``report``) and synthetic logs (``synth``)."""
from .errors import ApplyError, LogError  # noqa: F401
