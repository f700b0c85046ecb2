"""``calwatch daemon``: the monitor service (scheduler, metrics, HTTP API)."""

from __future__ import annotations

import click

from cli.context import CliContext

__all__ = ["daemon"]


@click.command()
@click.option(
    "--check-every",
    "check_every_s",
    type=click.FloatRange(min=0.1),
    default=None,
    help="Accelerated (demo): check every camera every N seconds instead of the shifts.",
)
@click.option("--port", type=click.IntRange(0, 65535), default=None, help="Override [daemon] port.")
@click.pass_obj
def daemon(ctx: CliContext, check_every_s: float | None, port: int | None) -> None:
    """Run the monitor service until SIGTERM: shift checks, /metrics, the HTTP API."""
    from monitor.daemon.run import run_daemon  # noqa: PLC0415 (uvicorn+fastapi only for the daemon)

    raise SystemExit(
        run_daemon(ctx.db_url, ctx.config_path, check_every_s=check_every_s, port=port)
    )
