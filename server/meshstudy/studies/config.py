"""The study-config schema (YAML in ``study_configs/``) and its loader.

The schema is split by concern: :mod:`meshstudy.studies.stimuli` describes models and variants (what is
shown), :mod:`meshstudy.studies.protocol` describes method, scale, phases, order, quality control and
rendering (how it is shown). This module only composes them and turns validation errors into messages that
name the file, the field and what is expected.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Any

import yaml
from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, ValidationError, field_validator, model_validator
from pydantic_core import PydanticCustomError

from meshstudy.errors import ConfigError
from meshstudy.studies.protocol import (
    Method,
    OrderRules,
    Phases,
    QualityControl,
    Rendering,
    Scale,
    protocol_problems,
)
from meshstudy.studies.stimuli import ORIGINAL, ModelSpec, check_unique_model_ids

MODELS_DIR_ENV = "MESHSTUDY_MODELS_DIR"


class StudyConfig(BaseModel):
    """A whole study: identity, stimuli and protocol."""

    model_config = ConfigDict(extra="forbid")

    id: str = Field(pattern=r"^[a-z0-9][a-z0-9_-]{0,63}$", description="URL-safe study id, e.g. 'demo'")
    title: str
    description: str = ""
    models: list[ModelSpec] = Field(min_length=1)
    method: Method = Field(default_factory=Method)
    scale: Scale = Field(default_factory=Scale)
    phases: Phases = Field(default_factory=Phases)
    order: OrderRules = Field(default_factory=OrderRules)
    quality: QualityControl = Field(default_factory=QualityControl)
    rendering: Rendering = Field(default_factory=Rendering)
    _source: str = PrivateAttr(default="<config>")  # the file it was read from, for error messages

    @field_validator("models")
    @classmethod
    def _unique_model_ids(cls, value: list[ModelSpec]) -> list[ModelSpec]:
        return check_unique_model_ids(value)

    @model_validator(mode="after")
    def _protocol_refs(self) -> StudyConfig:
        """Training, practice and gold pairs must name existing stimuli (protocol.protocol_problems)."""
        variants = {m.id: {ORIGINAL, *(v.id for v in m.variants)} for m in self.models}
        problems = protocol_problems(variants, scale=self.scale, phases=self.phases, quality=self.quality)
        if problems:
            raise PydanticCustomError("protocol_refs", "{problems}", {"problems": "; ".join(problems)})
        return self

    @property
    def source(self) -> str:
        """Where the config was read from (a file path, or ``<config>``), for error messages."""
        return self._source


def format_validation_error(source: str, exc: ValidationError) -> str:
    """One line per problem: ``file: field.path: message (got value)``."""
    lines = []
    for err in exc.errors():
        loc = ".".join(str(p) for p in err["loc"]) or "(top level)"
        got = err.get("input")
        shown = "" if isinstance(got, dict | list) or got is None else f" (got {got!r})"
        lines.append(f"{source}: {loc}: {err['msg']}{shown}")
    return "; ".join(lines)


def parse_study_config(data: Any, source: str = "<config>") -> StudyConfig:
    """Validate already-parsed YAML/JSON data; :class:`ConfigError` names the field and the problem."""
    if not isinstance(data, dict):
        raise ConfigError(f"{source}: a study config must be a mapping with 'id', 'title' and 'models'")
    try:
        config = StudyConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_validation_error(source, exc)) from None
    config._source = source
    return config


def load_study_config(path: str | os.PathLike[str]) -> StudyConfig:
    """Read and validate a YAML study config."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"{p}: no such study config file")
    try:
        data = yaml.safe_load(p.read_text(encoding="utf-8"))
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ConfigError(f"{p}: not valid YAML{where}: {getattr(exc, 'problem', exc)}") from None
    return parse_study_config(data, str(p))
