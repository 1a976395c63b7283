"""Schema of how a study is run: method, scale, phases, order, quality control, rendering.

(Skeleton: the server work fills this in.)
"""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid")


class Method(_Strict):
    kind: str = "double_stimulus"


class Scale(_Strict):
    min: int = 0
    max: int = 10


class Phases(_Strict):
    consent: str = ""


class OrderRules(_Strict):
    seed: int = 0


class QualityControl(_Strict):
    min_viewing_seconds: float = 0.0


class Rendering(_Strict):
    background: str = "#000000"
