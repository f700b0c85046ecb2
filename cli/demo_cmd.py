"""``calwatch demo``: the whole story on the virtual cell and the embedded defaults."""

from __future__ import annotations

from pathlib import Path

import click

__all__ = ["demo"]


@click.command()
@click.option(
    "--workdir",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("calwatch-demo"),
    show_default=True,
    help="Where the demo writes everything (replaced if it holds an earlier demo).",
)
@click.option("--serve", is_flag=True, help="Keep the daemon running at the end (Ctrl-C stops).")
def demo(workdir: Path, serve: bool) -> None:
    """Calibrate, register, commission, monitor, log picks, nudge, alarm, re-anchor, verify,
    recalibrate."""
    from monitor.demo.run import run_demo  # noqa: PLC0415 (renderer and daemon only for the demo)

    s = run_demo(workdir, click.echo, serve=serve)
    click.echo("\nwhere everything is:")
    click.echo(f"  registry database  {s.db_url}")
    click.echo(f"  configuration      {s.config}")
    for r in s.reports:
        click.echo(f"  report             {r}")
    click.echo(f"  pick log (MCAP)    {s.pick_dir}")
    click.echo(f"  daemon log         {s.workdir / 'daemon.log'}")
    click.echo(f"  metrics            {s.metrics_url} (while the daemon runs: demo --serve)")
    click.echo(f"  verdicts seen      {' -> '.join(s.verdicts)}")
    click.echo(f"try: calwatch --db {s.db_url} status; calwatch review verify {s.pick_dir}/*.mcap")
