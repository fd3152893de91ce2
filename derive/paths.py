"""Where the repository keeps its models and the built-in model's generated code (no
imports beyond pathlib: the log format reads the built-in model file without the derivation)."""
from __future__ import annotations

from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
BUILTIN_MODELS = ROOT / "models"
GENERATED = ROOT / "generated"      # the built-in model's generated code (committed)
DEFAULT_MODEL = BUILTIN_MODELS / "cat262c.toml"
