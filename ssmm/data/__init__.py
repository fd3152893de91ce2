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
- identification of missing effects from the library in derive/effects (``identify/``, one
  module per stage), writing them into the model file (``apply``), the report (``report``,
  ``report_html``) and synthetic logs (``synth``, ``synth_control``, ``synth_manoeuvre``)."""
from .errors import ApplyError, LogError  # noqa: F401
