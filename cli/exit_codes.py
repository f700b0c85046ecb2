"""The exit codes of every calwatch command: one table, so that a script or a cron job can act
on a verdict without parsing text.

0-3 say whether the command ran; 10-13 say what a command that ran found, for every command
that reports a verdict (``monitor check``; the gates and diagnostics of ``register`` and
``calibrate``; ``review verify``; ``status``). The verdict codes sit above 3 so that they never
collide with the error codes, and each keeps its meaning across commands:

====  ==============  ===========================================================================
code  name            meaning
====  ==============  ===========================================================================
0     ok              done; the verdict, if any, is good (check ``ok``; gates passed; files verify)
1     error           a calwatch error: bad input, a refused operation, nothing could be solved
2     usage           the command line does not parse (click)
3     internal        an unexpected internal error (its type is printed; traceback with ``-vv``)
10    warn            done, look at it: check ``warn``; ``status``: a stale active calibration;
                      ``review show``: the pick's file is gone (answered from the index)
11    alarm           a verdict against: check ``alarm``; a gate failed (``register`` stored it
                      as rejected; ``activate`` of such a version without ``--force``); a solve
                      with error diagnostics (not registered); a file fails verification;
                      ``monitor reanchor``: the lens changed; ``monitor verify``: it disagrees
12    failed          no verdict could be reached: check ``failed`` (camera, fiducial, frames)
13    uncommissioned  nothing valid to compare with: check ``uncommissioned`` (no reference for
                      the active calibration set)
====  ==============  ===========================================================================

Verdict output (text or ``--json``) is printed in full before the command exits with its code.
"""

from __future__ import annotations

from enum import IntEnum

import click

from registry.core.drift import Verdict
from registry.errors import AcceptanceGateFailed, CalibrationRefused, CalwatchError

__all__ = [
    "EXIT_CODES_HELP",
    "ExitCode",
    "VerdictError",
    "code_for_error",
    "code_for_verdict",
    "exit_with",
]


class ExitCode(IntEnum):
    """Exit codes of ``calwatch`` (module docstring: the table)."""

    OK = 0
    ERROR = 1
    USAGE = 2
    INTERNAL = 3
    WARN = 10
    ALARM = 11
    FAILED = 12
    UNCOMMISSIONED = 13


_CHECK = {
    Verdict.OK: ExitCode.OK,
    Verdict.WARN: ExitCode.WARN,
    Verdict.ALARM: ExitCode.ALARM,
    Verdict.FAILED: ExitCode.FAILED,
    Verdict.UNCOMMISSIONED: ExitCode.UNCOMMISSIONED,
}

_ERROR_VERDICTS: tuple[tuple[type[CalwatchError], ExitCode], ...] = (
    (AcceptanceGateFailed, ExitCode.ALARM),
    (CalibrationRefused, ExitCode.ALARM),
)
"""Errors that are verdicts: raised after the command printed its result."""

EXIT_CODES_HELP = (
    "Exit codes: 0 ok; 10 warn; 11 alarm (also: a gate failed, a solve with error diagnostics, "
    "a file fails verification); 12 failed (no verdict could be reached); 13 uncommissioned; "
    "1 error; 2 usage; 3 internal error."
)
"""The table in one line, for ``--help`` epilogs."""


class VerdictError(CalwatchError):
    """A command's verdict against, as an error: its message is printed, then exit ``code``."""

    def __init__(self, code: ExitCode, message: str) -> None:
        self.code = code
        super().__init__(message)


def code_for_verdict(verdict: Verdict) -> ExitCode:
    """The exit code of a fiducial check's verdict."""
    return _CHECK[verdict]


def code_for_error(exc: CalwatchError) -> ExitCode:
    """The exit code of a calwatch error: a verdict's code for the errors that are verdicts,
    else :attr:`ExitCode.ERROR`."""
    if isinstance(exc, VerdictError):
        return exc.code
    for kind, code in _ERROR_VERDICTS:
        if isinstance(exc, kind):
            return code
    return ExitCode.ERROR


def exit_with(code: ExitCode) -> None:
    """End the command with ``code`` after its output (nothing happens for ``OK``)."""
    if code is not ExitCode.OK:
        raise click.exceptions.Exit(int(code))
