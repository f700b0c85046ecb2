"""The one place where errors become a one-line message and an exit code.

Exit codes are the table of :mod:`cli.exit_codes`: 0 ok; 1 a calwatch error (bad input,
refused operation, failed solve); 2 usage (click); 3 an unexpected internal error (reported
with its type, traceback with ``-vv``); 10-13 verdicts (warn, alarm, failed, uncommissioned).
The errors that are verdicts (an acceptance gate failed, a solve with error diagnostics,
:class:`~cli.exit_codes.VerdictError`) get their verdict's code from
:func:`~cli.exit_codes.code_for_error`; a command that reports a verdict without an error ends
with :func:`~cli.exit_codes.exit_with`.
"""

from __future__ import annotations

import logging

import click

from cli.exit_codes import ExitCode, code_for_error
from registry.errors import CalwatchError

__all__ = ["EXIT_ERROR", "EXIT_INTERNAL", "run_mapped"]

EXIT_ERROR = int(ExitCode.ERROR)
EXIT_INTERNAL = int(ExitCode.INTERNAL)

log = logging.getLogger("calwatch")


def run_mapped(group: click.Group) -> int:
    """Run ``group`` standalone-off and map exceptions to ``calwatch: error: ...`` and a code."""
    try:
        # Standalone-off, click returns the code of an explicit exit (``exit_with``, ``--help``)
        # instead of raising it; commands themselves return None.
        returned = group.main(standalone_mode=False)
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
        return int(code_for_error(exc))
    except OSError as exc:
        click.echo(f"calwatch: error: {exc}", err=True)
        return EXIT_ERROR
    except Exception as exc:  # the last resort: never a bare traceback at an operator
        log.debug("internal error", exc_info=True)
        click.echo(f"calwatch: internal error: {type(exc).__name__}: {exc}", err=True)
        return EXIT_INTERNAL
    return returned if isinstance(returned, int) else 0
