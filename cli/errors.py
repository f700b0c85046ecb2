"""The one place where errors become a one-line message and an exit code.

Exit codes: 0 ok; 1 a calwatch error (bad input, refused operation, failed solve); 2 usage
(click); 3 an unexpected internal error (reported with its type, traceback with ``-vv``).
"""

from __future__ import annotations

import logging

import click

from registry.errors import CalwatchError

__all__ = ["EXIT_ERROR", "EXIT_INTERNAL", "run_mapped"]

EXIT_ERROR = 1
EXIT_INTERNAL = 3

log = logging.getLogger("calwatch")


def run_mapped(group: click.Group) -> int:
    """Run ``group`` standalone-off and map exceptions to ``calwatch: error: ...`` and a code."""
    try:
        group.main(standalone_mode=False)
    except click.exceptions.Abort:
        click.echo("calwatch: aborted", err=True)
        return EXIT_ERROR
    except click.ClickException as exc:
        exc.show()
        return exc.exit_code
    except click.exceptions.Exit as exc:
        return int(exc.exit_code)
    except CalwatchError as exc:
        click.echo(f"calwatch: error: {exc}", err=True)
        return EXIT_ERROR
    except OSError as exc:
        click.echo(f"calwatch: error: {exc}", err=True)
        return EXIT_ERROR
    except Exception as exc:  # the last resort: never a bare traceback at an operator
        log.debug("internal error", exc_info=True)
        click.echo(f"calwatch: internal error: {type(exc).__name__}: {exc}", err=True)
        return EXIT_INTERNAL
    return 0
