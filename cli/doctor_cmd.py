"""``calwatch doctor``: versions, what OpenCV can open, config, database, writable directories."""

from __future__ import annotations

import json

import click

from cli.context import CliContext

__all__ = ["doctor"]


@click.command()
@click.option("--json", "as_json", is_flag=True, help="One JSON object per finding.")
@click.pass_obj
def doctor(ctx: CliContext, as_json: bool) -> None:
    """Check this machine: versions, OpenCV video I/O, config, database, data directories.

    Exit 0 when everything is usable, 1 when a finding is not (each printed as FAIL)."""
    from monitor.daemon.doctor import diagnose  # noqa: PLC0415 (cv2, SQLAlchemy only for this command)

    findings = diagnose(ctx.db_url, ctx.config_path)
    for f in findings:
        if as_json:
            click.echo(json.dumps({"topic": f.topic, "ok": f.ok, "detail": f.detail}))
        else:
            click.echo(f"{'ok  ' if f.ok else 'FAIL'}  {f.topic}: {f.detail}")
    if not all(f.ok for f in findings):
        raise SystemExit(1)
