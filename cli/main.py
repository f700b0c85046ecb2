"""The ``calwatch`` console script: a click group whose commands live in one module each.

Commands are thin: parse, call into ``monitor``/``registry``, render (human text or ``--json``).
Errors are mapped to a one-line message and an exit code in one place, :mod:`cli.errors`.
"""

from __future__ import annotations

import importlib
import logging
import sys

import click

from cli.context import CliContext
from cli.errors import run_mapped
from cli.exit_codes import EXIT_CODES_HELP

__all__ = ["cli", "main"]

# "module:attribute" of each top-level command, in the order `calwatch --help` lists them.
# Imported lazily only to keep the list in one place; every entry must exist.
COMMANDS: list[str] = [
    "cli.demo_cmd:demo",
    "cli.calibrate_cmd:calibrate",
    "cli.budget_cmd:budget",
    "cli.sim_cmd:sim",
    "cli.db_cmd:db",
    "cli.register_cmd:register",
    "cli.import_cmd:import_cmd",
    "cli.registry_cmds:list_cmd",
    "cli.registry_cmds:show",
    "cli.registry_cmds:history",
    "cli.registry_cmds:activate",
    "cli.registry_cmds:rollback",
    "cli.registry_cmds:diff",
    "cli.registry_cmds:export",
    "cli.registry_cmds:active",
    "cli.registry_cmds:status",
    "cli.monitor_cmd:monitor",
    "cli.daemon_cmd:daemon",
    "cli.doctor_cmd:doctor",
    "cli.review_cmd:review",
]


@click.group(context_settings={"help_option_names": ["-h", "--help"]}, epilog=EXIT_CODES_HELP)
@click.option(
    "--db",
    "db_url",
    envvar="CALWATCH_DB",
    default=None,
    help="Registry database URL (SQLAlchemy form). Default: SQLite in the data directory.",
)
@click.option(
    "--config",
    "config_path",
    envvar="CALWATCH_CONFIG",
    type=click.Path(dir_okay=False),
    default=None,
    help="calwatch TOML configuration file (must exist when given).",
)
@click.option("-v", "--verbose", count=True, help="More log output on stderr (-v info, -vv debug).")
@click.version_option(package_name="calwatch")
@click.pass_context
def cli(ctx: click.Context, db_url: str | None, config_path: str | None, verbose: int) -> None:
    """calwatch: versioned, monitored calibration for vision-guided robot cells."""
    level = logging.WARNING - 10 * min(verbose, 2)
    logging.basicConfig(
        level=level, stream=sys.stderr, format="%(levelname)s %(name)s: %(message)s"
    )
    ctx.obj = CliContext(db_url=db_url, config_path=config_path)


for _entry in COMMANDS:
    _module, _, _attr = _entry.partition(":")
    cli.add_command(getattr(importlib.import_module(_module), _attr))


def main() -> None:
    """Entry point of the ``calwatch`` script."""
    sys.exit(run_mapped(cli))


if __name__ == "__main__":
    main()
