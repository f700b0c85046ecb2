"""The API token from a systemd credential ($CREDENTIALS_DIRECTORY/NAME)."""

from __future__ import annotations

from pathlib import Path

import pytest

from monitor.config import DaemonSettings
from monitor.daemon.credentials import CredentialUnavailable, daemon_token


def settings(**kw: object) -> DaemonSettings:
    return DaemonSettings.model_validate(kw)


def test_the_token_is_read_from_the_credentials_directory(tmp_path: Path) -> None:
    (tmp_path / "token").write_text("s3cret\n")
    env = {"CREDENTIALS_DIRECTORY": str(tmp_path)}
    assert daemon_token(settings(token_credential="token"), env) == "s3cret"
    assert daemon_token(settings(token="plain"), {}) == "plain"
    assert daemon_token(settings(), env) is None


@pytest.mark.parametrize(
    ("content", "env_dir", "match"),
    [
        (None, False, r"\$CREDENTIALS_DIRECTORY is not set"),
        (None, True, "cannot read .*token: No such file"),
        ("", True, "must hold one token"),
        ("two words", True, "must hold one token"),
        ("x" * 5000, True, "over 4096 bytes"),
    ],
)
def test_a_missing_or_malformed_credential_says_what_to_do(
    tmp_path: Path, content: str | None, env_dir: bool, match: str
) -> None:
    if content is not None:
        (tmp_path / "token").write_text(content)
    env = {"CREDENTIALS_DIRECTORY": str(tmp_path)} if env_dir else {}
    with pytest.raises(CredentialUnavailable, match=match) as err:
        daemon_token(settings(token_credential="token"), env)
    assert "LoadCredential=token:/etc/calwatch/token" in str(err.value)


def test_token_and_credential_together_are_refused() -> None:
    with pytest.raises(ValueError, match="both set"):
        daemon_token(settings(token="a", token_credential="token"), {})
