"""Settings from the environment, and the researcher-token rules for loopback and public binds."""

from __future__ import annotations

import pytest
from pydantic import SecretStr

from meshstudy.errors import ConfigError
from meshstudy.settings import Settings, is_loopback, resolve_researcher_token


def test_env_prefix(monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("MESHSTUDY_DATABASE_URL", "sqlite:///elsewhere.sqlite")
    monkeypatch.setenv("MESHSTUDY_RESEARCHER_TOKEN", "t" * 20)
    s = Settings()
    assert s.database_url == "sqlite:///elsewhere.sqlite" and s.researcher_token is not None
    assert s.researcher_token.get_secret_value() == "t" * 20


def test_loopback_without_token_generates_one() -> None:
    s, generated = resolve_researcher_token(Settings(researcher_token=None), "127.0.0.1")
    assert generated and len(generated) >= 24
    assert s.researcher_token is not None and s.researcher_token.get_secret_value() == generated
    _, again = resolve_researcher_token(Settings(researcher_token=None), "::1")
    assert again != generated


@pytest.mark.parametrize("token", [None, "", "change-me", "changeme", "short"])
def test_public_bind_with_empty_or_default_token_refuses(token: str | None) -> None:
    s = Settings(researcher_token=None if token is None else SecretStr(token))
    with pytest.raises(ConfigError, match=r"refusing to serve on the public address 0\.0\.0\.0"):
        resolve_researcher_token(s, "0.0.0.0")


def test_public_bind_with_a_real_token_is_allowed() -> None:
    token = "x8Jk2mQ9vL4nR7tB1cY6"
    s, generated = resolve_researcher_token(Settings(researcher_token=SecretStr(token)), "192.168.1.10")
    assert generated is None and s.researcher_token is not None


def test_is_loopback() -> None:
    assert is_loopback("127.0.0.1") and is_loopback("localhost") and is_loopback("::1") and is_loopback("127.1.2.3")
    assert not is_loopback("0.0.0.0") and not is_loopback("10.0.0.1") and not is_loopback("example.org")


def test_serve_refuses_public_bind_as_one_line(monkeypatch: pytest.MonkeyPatch,
                                               capsys: pytest.CaptureFixture[str]) -> None:
    from meshstudy.cli import main

    monkeypatch.setenv("MESHSTUDY_RESEARCHER_TOKEN", "changeme")
    assert main(["serve", "--host", "0.0.0.0", "--port", "8999"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "refusing to serve" in err and "Traceback" not in err
