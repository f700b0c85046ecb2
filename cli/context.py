"""What the top-level ``calwatch`` options hand to every command."""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["CliContext"]


@dataclass
class CliContext:
    """Global options: the registry database URL and the config file, as given (or ``None``)."""

    db_url: str | None
    config_path: str | None
