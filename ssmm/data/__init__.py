"""Closing the loop with measured data, one job per module, in the order a log passes:

- reading: ``logs`` (read, validate, write), ``log_format`` (columns, limits, thresholds),
  ``log_gaps`` (gaps and isolated spikes), ``log_sidecar`` (metadata), ``log_source`` (other
  formats: the ROS 2 bag registers itself from ssmm/bag);
- the residual of a model against a log: ``smoothing`` (uniform grid, Savitzky–Golay stretch by
  stretch), ``signals`` (the smoothed log and what is derived from it: ``prepare``) on
  ``geometry``, ``axles`` (the yaw balance), ``kinematics`` (the manipulator's chain) and
  ``kernels`` (the emitted inverse dynamics and wheel depth); ``channels`` (with
  ``channel_names``); ``statistics`` (autocorrelation, effective sample size, Ljung–Box);
  ``residual`` (the per-channel report);
- the evidence before the physics: ``evidence``, ``frames_check``, ``quality``, ``offsets``,
  ``floor``;
- a long log's memory: ``heap`` (freed memory handed back between the stages);
- identification of missing effects from the library (``identify/``, one module per stage;
  ``effects/``: what identification knows of each effect of derive/effects under its id, and
  the sensor effects), writing them into the model file (``apply``), the report (``report``,
  ``report_html``) and synthetic logs (``synth``, ``synth_control``, ``synth_manoeuvre``)."""
from .errors import ApplyError, LogError  # noqa: F401
