"""What the registry commands share: the stream-key options and opening the registry."""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from typing import Any, TypeVar, cast

import click
from pydantic import ValidationError

from cli.context import CliContext
from registry.artefacts import ArtefactKind, StreamKey, describe_validation_error
from registry.connect import open_configured_registry, registry_target, sqlite_path
from registry.errors import InvalidInput
from registry.settings import DbTarget, RegistrySettings
from registry.store import Registry

__all__ = ["db_target", "key_options", "open_registry", "parse_kind", "sqlite_path"]

F = TypeVar("F", bound=Callable[..., Any])

KINDS = ", ".join(k.value for k in ArtefactKind)


def parse_kind(text: str) -> ArtefactKind:
    try:
        return ArtefactKind(text)
    except ValueError:
        raise InvalidInput(f"unknown kind {text!r}: expected one of {KINDS}") from None


def _make_key(
    kind: str, camera: str, lens: str, part: str | None = None, gripper: str | None = None
) -> StreamKey:
    try:
        return StreamKey(
            kind=parse_kind(kind), camera=camera, lens=lens, part=part, gripper=gripper
        )
    except ValidationError as exc:
        raise InvalidInput(f"stream key: {describe_validation_error(exc)}") from exc


def key_options(fn: F) -> F:
    """KIND argument plus --camera, --lens, --part, --gripper, handed to the command as one
    validated ``key: StreamKey`` (a bad kind or name is refused with :class:`InvalidInput`)."""

    @functools.wraps(fn)
    def with_key(
        *args: Any,
        kind: str,
        camera: str,
        lens: str,
        part: str | None,
        gripper: str | None,
        **kwargs: Any,
    ) -> Any:
        return fn(*args, key=_make_key(kind, camera, lens, part, gripper), **kwargs)

    command: Any = with_key
    for opt in reversed(
        [
            click.argument("kind", metavar="KIND"),
            click.option("--camera", required=True, help="Camera serial."),
            click.option("--lens", required=True, help="Lens and its fixed settings."),
            click.option(
                "--part",
                default=None,
                help="Part (grasp streams; `verify`: the second fiducial's reference).",
            ),
            click.option("--gripper", default=None, help="Gripper (grasp streams, optional)."),
        ]
    ):
        command = opt(command)
    return cast("F", command)


def db_target(ctx: CliContext) -> tuple[DbTarget, RegistrySettings]:
    """The resolved database and the ``[registry]`` settings."""
    return registry_target(ctx.db_url, ctx.config_path)


@contextmanager
def open_registry(ctx: CliContext, *, create_default: bool = False) -> Iterator[Registry]:
    """The registry of ``--db``/config; refuses an unmigrated DB with SchemaMismatch
    (``create_default``: ``register`` may create the brand-new embedded default)."""
    registry = open_configured_registry(ctx.db_url, ctx.config_path, create_default=create_default)
    try:
        yield registry
    finally:
        registry.close()
