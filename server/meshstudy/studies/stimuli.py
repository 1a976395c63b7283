"""Schema of a study's stimuli: models (a builtin shape or a file) and their variants.

(Skeleton: the generation work fills this in.)
"""

from __future__ import annotations

from typing import Any

from pydantic import BaseModel, ConfigDict, Field


class VariantSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    id: str
    distortion: str | None = None
    params: dict[str, Any] = Field(default_factory=dict)
    seed: int = 0
    file: str | None = None


class ModelSpec(BaseModel):
    model_config = ConfigDict(extra="forbid")

    id: str
    shape: str | None = None
    file: str | None = None
    variants: list[VariantSpec] = Field(default_factory=list)
