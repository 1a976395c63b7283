"""The protocol schema: the paper's defaults, and mistakes reported with the field and the fix."""

from __future__ import annotations

from typing import Any

import pytest

from meshstudy.errors import ConfigError
from meshstudy.studies.config import parse_study_config
from meshstudy.studies.protocol import Phases, Rendering, Scale


def config(**protocol: Any) -> dict[str, Any]:
    return {"id": "t", "title": "T", "models": [{"id": "king", "shape": "chess_king", "variants": [
        {"id": "noise-1", "distortion": "noise", "params": {"amplitude": 0.001}}]}], **protocol}


def test_defaults_are_the_papers_conditions() -> None:
    cfg = parse_study_config(config())
    assert cfg.method.kind == "double_stimulus"
    assert (cfg.scale.min, cfg.scale.max) == (0, 10)
    assert cfg.scale.labels[0] == "identical" and cfg.scale.labels[10] == "very dissimilar"
    r = Rendering()
    assert r.background == "#000000" and r.light.type == "point" and r.light.color == "#ffffff"
    assert r.material.color != r.background and not r.pan
    assert any(q.id == "knows_computer_graphics" for q in Phases().questionnaire)
    assert cfg.quality.hidden_reference_per_model == 1


@pytest.mark.parametrize(("protocol", "expected"), [
    ({"scale": {"min": 5, "max": 5}}, "scale: Value error, scale.max (5) must be greater"),
    ({"scale": {"labels": {11: "x"}}}, "outside the scale 0..10"),
    ({"method": {"kind": "pairwise"}}, "method.kind"),
    ({"phases": {"training": [{"model": "king", "variant": "noise-9", "stated_score": 10}]}},
     "phases.training.0.variant: model 'king' has no variant 'noise-9'"),
    ({"phases": {"training": [{"model": "king", "variant": "original", "stated_score": 12}]}},
     "phases.training.0.stated_score: 12 is outside the scale"),
    ({"phases": {"practice": [{"model": "horse"}]}}, "phases.practice.0.model: unknown model 'horse'"),
    ({"phases": {"redirect_url_template": "https://x/?cc={code}"}}, "unknown placeholder(s) ['code']"),
    ({"phases": {"questionnaire": [{"id": "q", "label": "Q", "kind": "choice"}]}}, "give its 'choices'"),
    ({"quality": {"gold": [{"model": "king", "variant": "noise-1", "min_score": 8, "max_score": 3}]}},
     "max_score must be >= min_score"),
    ({"rendering": {"background": "black"}}, "rendering.background"),
    ({"order": {"repetitions": 0}}, "order.repetitions"),
    ({"phases": {"consent": "x"}}, "phases.consent: Extra inputs are not permitted"),
])
def test_mistakes_name_the_field(protocol: dict[str, Any], expected: str) -> None:
    with pytest.raises(ConfigError) as err:
        parse_study_config(config(**protocol), "study.yaml")
    assert str(err.value).startswith("study.yaml: ")
    assert expected in str(err.value)


def test_redirect_template_accepts_prolific_placeholders() -> None:
    p = Phases(redirect_url_template="https://app.prolific.com/submissions/complete?cc={completion_code}&p={PROLIFIC_PID}")
    assert p.redirect_url_template is not None


def test_scale_contains() -> None:
    s = Scale(min=1, max=5)
    assert s.contains(1) and s.contains(5) and not s.contains(0) and not s.contains(6)
    assert s.labels == {1: "identical", 5: "very dissimilar"}  # default labels follow the scale
