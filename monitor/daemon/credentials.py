"""The API bearer token from a systemd credential (``LoadCredential=NAME:PATH``).

systemd copies ``PATH`` into a private directory only the service's (dynamic) user can read and
names it in ``$CREDENTIALS_DIRECTORY``; the token never appears in the environment, in
``systemctl show`` or in the world-readable unit. ``[daemon] token_credential = "NAME"`` reads
``$CREDENTIALS_DIRECTORY/NAME`` (surrounding whitespace stripped).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

from monitor.config import DaemonSettings
from registry.errors import InvalidInput

__all__ = ["CredentialUnavailable", "daemon_token"]

MAX_TOKEN_BYTES = 4096


class CredentialUnavailable(InvalidInput):
    """A configured credential cannot be read (no credentials directory, missing, empty)."""

    def __init__(self, name: str, problem: str) -> None:
        self.name = name
        self.problem = problem
        super().__init__(
            f"[daemon] token_credential {name!r}: {problem} (systemd: LoadCredential={name}:"
            "/etc/calwatch/token in the unit; outside systemd set CREDENTIALS_DIRECTORY to a "
            f"directory holding a file {name!r})"
        )


def read_credential(name: str, environ: Mapping[str, str]) -> str:
    """The content of credential ``name`` in ``$CREDENTIALS_DIRECTORY``, stripped."""
    directory = environ.get("CREDENTIALS_DIRECTORY")
    if not directory:
        raise CredentialUnavailable(name, "$CREDENTIALS_DIRECTORY is not set")
    path = Path(directory) / name
    try:
        with path.open("rb") as f:
            data = f.read(MAX_TOKEN_BYTES + 1)
    except OSError as exc:
        raise CredentialUnavailable(name, f"cannot read {path}: {exc.strerror}") from exc
    if len(data) > MAX_TOKEN_BYTES:
        raise CredentialUnavailable(name, f"{path} is over {MAX_TOKEN_BYTES} bytes")
    try:
        value = data.decode("utf-8").strip()
    except UnicodeDecodeError as exc:
        raise CredentialUnavailable(name, f"{path} is not UTF-8 text") from exc
    if not value or any(c.isspace() or not c.isprintable() for c in value):
        raise CredentialUnavailable(
            name, f"{path} must hold one token: printable, no spaces (found {len(value)} chars)"
        )
    return value


def daemon_token(settings: DaemonSettings, environ: Mapping[str, str]) -> str | None:
    """The bearer token: ``token`` (file or CALWATCH_DAEMON_TOKEN) or ``token_credential``."""
    if settings.token is not None and settings.token_credential is not None:
        raise InvalidInput(
            "[daemon] token and token_credential are both set: keep one (a systemd "
            "credential is preferred: the token stays out of the file and the environment)"
        )
    if settings.token_credential is not None:
        return read_credential(settings.token_credential, environ)
    return None if settings.token is None else settings.token.get_secret_value()
