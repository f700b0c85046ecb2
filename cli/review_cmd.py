"""``calwatch review``: forensic review of the pick log (file-level tools: verify, repair).

The DB-backed commands (list, show, export, replay, timeline, reindex) are in
:mod:`cli.review_db` and read the registry's pick index.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import click

from cli import review_db
from cli.exit_codes import EXIT_CODES_HELP, ExitCode, VerdictError
from monitor.picklog import CorruptMcapFile, directory_in_use, repair_file, verify_file
from registry.errors import CalwatchError

__all__ = ["review"]

_ACTIVE = ".mcap.active"


@click.group()
def review() -> None:
    """Review the pick log: find, show, export and replay picks; verify and repair files."""


@review.command("verify", epilog=EXIT_CODES_HELP)
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--json", "as_json", is_flag=True, help="One JSON object per file on stdout.")
def verify_cmd(files: tuple[Path, ...], as_json: bool) -> None:
    """Check FILES: readable, every message decodes, counts match the statistics, picks complete.

    Exits 11 (alarm) when any file fails verification, after reporting every file."""
    failed = 0
    for path in files:
        try:
            report = verify_file(path)
        except CorruptMcapFile as exc:
            failed += 1
            _emit(
                as_json,
                {"path": str(path), "ok": False, "problems": [exc.problem]},
                f"{path}: FAILED: {exc.problem}",
            )
            continue
        failed += not report.ok
        if report.ok:
            text = (
                f"{path}: ok: {report.picks} picks, {report.messages} messages, "
                f"{report.chunks} chunks"
            )
        else:
            text = f"{path}: FAILED: " + "; ".join(report.problems)
        _emit(as_json, report.to_dict(), text)
    if failed:
        raise VerdictError(ExitCode.ALARM, f"{failed} of {len(files)} files failed verification")


@review.command("repair")
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False, path_type=Path))
@click.option("--keep-name", is_flag=True, help=f"Do not rename '*{_ACTIVE}' to '*.mcap'.")
@click.option("--json", "as_json", is_flag=True, help="One JSON object per file on stdout.")
def repair_cmd(files: tuple[Path, ...], keep_name: bool, as_json: bool) -> None:
    """Repair unfinished or damaged FILES, keeping every intact pick.

    A torn tail (a crash) is cut and a fresh summary appended, in place. Damage in the middle
    (a chunk whose CRC fails) never touches the file: every intact chunk is copied into
    NAME.repaired.mcap beside it, which is verified. Symbolic links, empty files and files that
    are not MCAP are refused and left alone.
    """
    failed = 0
    for path in files:
        if path.name.endswith(_ACTIVE) and directory_in_use(path.parent):
            failed += 1
            msg = "a running pick logger is writing it (it repairs its leftovers at start-up)"
            _emit(
                as_json,
                {"path": str(path), "repaired": False, "error": msg},
                f"{path}: NOT REPAIRED: {msg}",
            )
            continue
        try:
            report = repair_file(path)
        except CalwatchError as exc:
            failed += 1
            _emit(
                as_json,
                {"path": str(path), "repaired": False, "error": str(exc)},
                f"{path}: NOT REPAIRED: {exc}",
            )
            continue
        out = report.to_dict()
        final = report.output or path
        target = path.with_name(path.name.removesuffix(_ACTIVE) + ".mcap")
        if (
            report.in_place
            and path.name.endswith(_ACTIVE)
            and not keep_name
            and not target.exists()
        ):
            os.replace(path, target)
            final = target
        out["output"] = str(final)
        if report.in_place:
            out["path"] = str(final)  # where the input now is (renamed '.mcap')
        if not report.repaired:
            text = f"{path}: complete already, nothing to repair"
        elif report.in_place:
            text = (
                f"{path}: repaired in place ({report.problem}): kept {report.picks} picks "
                f"({report.chunks} chunks, {report.messages} messages), dropped the torn tail "
                f"({report.dropped_bytes} bytes)"
            )
            if final != path:
                text += f" -> {final}"
        else:
            ranges = ", ".join(f"bytes {s.start}-{s.end}" for s in report.skipped)
            text = (
                f"{path}: damaged ({report.problem}): wrote {final} with every intact pick "
                f"({report.picks} picks, {report.chunks} chunks); skipped {ranges}; "
                f"the original is left as it is"
            )
        _emit(as_json, out, text)
    if failed:
        raise _Failed(f"{failed} of {len(files)} files could not be repaired")


class _Failed(CalwatchError):
    """Some files failed; each was reported on its own line already."""


def _emit(as_json: bool, obj: dict[str, object], text: str) -> None:
    click.echo(json.dumps(obj, sort_keys=True) if as_json else text)


for _cmd in (
    review_db.list_cmd,
    review_db.show_cmd,
    review_db.export_cmd,
    review_db.replay_cmd,
    review_db.timeline_cmd,
    review_db.reindex_cmd,
):
    review.add_command(_cmd)
