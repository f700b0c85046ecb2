"""Shared rendering for every command: human text or ``--json``, tables, times, hashes."""

from __future__ import annotations

import json
import logging
import math
from collections.abc import Callable, Sequence
from datetime import UTC, datetime, timedelta
from typing import Any

import click
from pydantic import BaseModel

from registry.errors import InvalidInput

__all__ = ["emit", "format_ns", "json_option", "parse_iso_ns", "short_hash", "table", "to_json"]

_EPOCH = datetime(1970, 1, 1, tzinfo=UTC)

log = logging.getLogger(__name__)

json_option = click.option("--json", "as_json", is_flag=True, help="Machine-readable JSON output.")


def _plain(data: Any) -> Any:
    if isinstance(data, BaseModel):
        return data.model_dump(mode="json")
    if isinstance(data, (list, tuple)):
        return [_plain(x) for x in data]
    if isinstance(data, dict):
        return {k: _plain(v) for k, v in data.items()}
    return data


def _finite(data: Any, path: str, bad: list[str]) -> Any:
    """``data`` with every NaN/infinity replaced by ``None`` (JSON ``null``); their paths are
    appended to ``bad``. JSON has no such numbers, and one old row holding one must not take a
    whole listing down."""
    if isinstance(data, float) and not math.isfinite(data):
        bad.append(f"{path or '.'}={data!r}")
        return None
    if isinstance(data, list):
        return [_finite(x, f"{path}[{i}]", bad) for i, x in enumerate(data)]
    if isinstance(data, dict):
        return {k: _finite(v, f"{path}.{k}", bad) for k, v in data.items()}
    return data


def to_json(data: Any) -> str:
    """Sorted, indented JSON of ``data`` (models, lists, dicts); a non-finite number becomes
    ``null`` with a warning naming where it was."""
    bad: list[str] = []
    clean = _finite(_plain(data), "", bad)
    if bad:
        shown = ", ".join(bad[:5]) + (f" and {len(bad) - 5} more" if len(bad) > 5 else "")
        log.warning("non-finite number(s) written as null in the JSON output: %s", shown)
    return json.dumps(clean, indent=2, sort_keys=True, allow_nan=False)


def emit(data: Any, as_json: bool, human: Callable[[], str]) -> None:
    """Print ``data`` as sorted JSON (:func:`to_json`), or the text ``human()`` builds."""
    if as_json:
        click.echo(to_json(data))
    else:
        text = human()
        if text:
            click.echo(text.rstrip("\n"))


def table(headers: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    """Left-aligned columns separated by two spaces."""
    cells = [[str(h) for h in headers]] + [["-" if c is None else str(c) for c in r] for r in rows]
    widths = [max(len(r[i]) for r in cells) for i in range(len(headers))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in cells
    )


def format_ns(t_ns: int) -> str:
    """ISO 8601 UTC with microseconds, e.g. ``2026-12-13T01:02:03.456789Z``."""
    dt = _EPOCH + timedelta(microseconds=t_ns // 1000)
    return dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def parse_iso_ns(text: str) -> int:
    """int ns UTC from ISO 8601 with an explicit offset (``Z`` or ``+02:00``)."""
    try:
        dt = datetime.fromisoformat(text)
    except ValueError as exc:
        raise InvalidInput(
            f"--at {text!r} is not ISO 8601: expected e.g. 2026-12-13T01:02:03Z"
        ) from exc
    if dt.tzinfo is None:
        raise InvalidInput(
            f"--at {text!r} has no UTC offset: add Z or +HH:MM (times are never guessed as local)"
        )
    return ((dt - _EPOCH) // timedelta(microseconds=1)) * 1000


def short_hash(content_hash: str) -> str:
    return content_hash.removeprefix("sha256:")[:12]
