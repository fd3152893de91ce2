"""The identification's settings: the held-out window, the selection's thresholds, the
bootstrap, the whiteness and structure tests (ssmm/data/identify/__init__.py, "Method")."""
from __future__ import annotations

from dataclasses import dataclass, field

from ..signals import Options


@dataclass
class Settings:
    holdout: float | None = None       # s; default max(5 s, 20 % of the log)
    folds: int = 5
    block: float = 2.0                 # bootstrap block length [s]
    bootstrap: int = 200
    bic_min: float = 10.0
    alpha: float = 0.01
    cv_min: float = 0.002
    min_explained: float = 0.01        # practical significance: share of the touched channels' SSE
    inclusion_min: float = 0.7
    confound_r: float = 0.9
    confound_bic: float = 10.0
    white_alpha: float = 1e-3
    structure_min: float = 0.25
    excess_max: float = 2.0            # a channel whose final RMS exceeds this × its noise floor is unexplained
    noise_floor: bool = True           # a channel's residual is never below the sensors' floor (floor.py)
    min_fit: float = 10.0              # s of training data at least
    consistency_alpha: float = 1e-3    # channel-wise estimates of one effect must agree (χ² test)
    max_effects: int = 4               # a residual that needs more effects than this is unexplained, not a sum of them
    bias_checks: bool = True           # refit on the log's halves and with the smoothing window ×½, ×2
    seed: int = 0
    candidates: tuple | None = None    # effect ids (default: the whole library)
    residual: Options = field(default_factory=Options)

    def holdout_for(self, duration: float) -> float:
        return self.holdout if self.holdout is not None else max(5.0, 0.2 * duration)
