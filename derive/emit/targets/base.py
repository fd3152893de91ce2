"""What a code-generation target is (``Target``) and the two ways an input element is read."""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable

# the folder of the targets: a target's templates are named relative to it ("c/model.c.j2")
FOLDER = Path(__file__).resolve().parent


@dataclass(frozen=True)
class Target:
    name: str
    printer: type
    read: Callable[[str, int], str]      # (input name, element index) -> the code that reads it
    outputs: dict                        # role -> (template under derive/emit/targets/, output path pattern)
    loads: str = "source"                # the role of the output the runtime loads
    # (another target, its text -> this one's): this target's printed code is that target's
    # spelled over, when both are rendered (one walk of the expressions for both)
    spelled_from: tuple | None = None

    def path(self, model: str, role: str | None = None) -> str:
        """The path (relative to generated/) of one output (default: the loaded one) for a model."""
        return self.outputs[role or self.loads][1].format(model=model)


def indexed(name: str, i: int) -> str:
    return f"{name}[{i}]"


def last_axis(name: str, i: int) -> str:           # vectorised: a batch of inputs along the leading axes
    return f"{name}[..., {i}]"
