"""``calwatch review list|show|export|replay|timeline|reindex``: review through the pick index.

Thin: parse, call :mod:`monitor.review`, render. Times in are ISO 8601 with an offset; times out
are UTC. Every read has ``--json``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import click

from cli.context import CliContext
from cli.exit_codes import ExitCode, exit_with
from cli.registry_opts import open_registry
from cli.render import emit, format_ns, json_option, parse_iso_ns, table
from monitor.picklog import PickFileRemoved, PickIndexEntry, PickOutcome
from monitor.picklog.reindex import reindex
from monitor.review import (
    export_pick,
    file_calibration,
    file_removed_note,
    last_check_before,
    list_picks,
    load_pick,
    lookup_pick,
    replay_pick,
    timeline,
)
from monitor.review import hand_eye_version as hand_eye_version_of
from monitor.review import intrinsics_version as intrinsics_version_of
from registry.db.engine import unavailable
from registry.errors import InvalidInput
from registry.gates import Grade
from registry.grasp_selection import select_grasp
from registry.version_flags import unmeasured_reason

__all__ = ["export_cmd", "list_cmd", "reindex_cmd", "replay_cmd", "show_cmd", "timeline_cmd"]

_OUTCOMES = [o.value for o in PickOutcome]


def _time(option: str, text: str | None) -> int | None:
    if text is None:
        return None
    try:
        return parse_iso_ns(text)
    except InvalidInput as exc:
        raise InvalidInput(str(exc).replace("--at", option, 1)) from None


def _window(since: str | None, until: str | None) -> tuple[int | None, int | None]:
    s, u = _time("--since", since), _time("--until", until)
    if s is not None and u is not None and u <= s:
        raise InvalidInput(f"--until {until} is not after --since {since}")
    return s, u


def _shown(text: object) -> str:
    """``text`` for a terminal: control characters (a newline in an old file's pick id) as
    Python escapes (``\\n``, ``\\x00``), so one pick stays one line."""
    s = str(text)
    return s if s.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in s)


def _removed_json(entry: PickIndexEntry) -> dict[str, Any]:
    note = file_removed_note(entry)
    if note is None:
        return {"file_removed": None}
    return {"file_removed": {"by": note.by, "on_utc": note.on_utc, "message": str(note)}}


def _file_cell(entry: PickIndexEntry) -> str:
    note = file_removed_note(entry)
    if note is None:
        return _shown(entry.file.name)
    what = "removed by retention" if note.by == "retention" else "file missing"
    return f"{what} on {note.on_utc}"


def _mm_deg(mm: float | None, deg: float | None) -> str:
    return "-" if mm is None or deg is None else f"{mm:.3f} mm, {deg:.4f} deg"


since_opt = click.option("--since", default=None, help="From this time (ISO 8601 with offset).")
until_opt = click.option("--until", default=None, help="Before this time (ISO 8601 with offset).")
camera_opt = click.option("--camera", default=None, help="Camera serial.")


@click.command("list")
@since_opt
@until_opt
@camera_opt
@click.option("--outcome", type=click.Choice(_OUTCOMES), default=None, help="Only this outcome.")
@click.option("--max-inliers", type=click.IntRange(min=0), default=None, help="Inliers <= N.")
@click.option("--limit", type=click.IntRange(min=1), default=None, help="At most N picks.")
@json_option
@click.pass_obj
def list_cmd(
    ctx: CliContext,
    since: str | None,
    until: str | None,
    camera: str | None,
    outcome: str | None,
    max_inliers: int | None,
    limit: int | None,
    as_json: bool,
) -> None:
    """Picks from the index, oldest first."""
    s, u = _window(since, until)
    with open_registry(ctx) as reg:
        rows = list_picks(
            reg.engine,
            since_ns=s,
            until_ns=u,
            camera=camera,
            outcome=outcome,
            max_inliers=max_inliers,
            limit=limit,
        )
    emit(
        [r.to_dict() | {"time_utc": format_ns(r.time_ns)} | _removed_json(r) for r in rows],
        as_json,
        lambda: (
            table(
                ["time (UTC)", "camera", "pick", "outcome", "inliers", "rms px", "file"],
                [
                    [
                        format_ns(r.time_ns),
                        _shown(r.camera),
                        _shown(r.pick_id),
                        _shown(r.outcome),
                        r.inliers,
                        None if r.reprojection_rms_px is None else f"{r.reprojection_rms_px:.3f}",
                        _file_cell(r),
                    ]
                    for r in rows
                ],
            )
            if rows
            else "no picks"
        ),
    )


@click.command("show")
@click.argument("pick_id")
@camera_opt
@json_option
@click.pass_obj
def show_cmd(ctx: CliContext, pick_id: str, camera: str | None, as_json: bool) -> None:
    """One pick: its record, the calibration active then, the last fiducial check before it.

    A pick whose file is gone (removed by retention) is answered from the index, with that note;
    exits 10 (warn) then."""
    with open_registry(ctx) as reg:
        entry = lookup_pick(reg.engine, pick_id, camera)
        removed = file_removed_note(entry)
        stored = None if removed is not None else load_pick(entry)
        active = reg.active_set_at(entry.camera, entry.time_ns, missing_ok=True)
        check = last_check_before(reg.engine, entry.camera, entry.time_ns)
        unmeasured = {
            v.key.kind.value: {
                "version": v.version,
                "grade": Grade.IMPORTED_UNMEASURED.value,
                "still_unmeasured": unmeasured_reason(reg, v) is not None,
            }
            for v in active
            if v.artefact.unmeasured is not None
        }
    active_rows = [
        {
            "kind": v.key.kind.value,
            "lens": v.key.lens,
            "part": v.key.part,
            "gripper": v.key.gripper,
            "version": v.version,
            "content_hash": v.content_hash,
        }
        for v in active
    ]
    if stored is None:
        assert removed is not None
        _show_removed(entry, removed, active_rows, check, unmeasured, as_json)
        return
    rec = stored.record
    by_kind = {a["kind"]: a["version"] for a in active_rows if a["part"] is None}
    grasp = select_grasp(
        (v for v in active if v.key.kind.value == "grasp"),
        rec.part,
        rec.gripper,
        lambda v: (v.key.part, v.key.gripper),
    )
    if grasp is not None:
        by_kind["grasp"] = grasp.version  # the offset of the part this pick was of
    mismatch = sorted(
        k for k, v in rec.calibration_versions.items() if k in by_kind and by_kind[k] != v
    )
    data: dict[str, Any] = {
        "index": entry.to_dict() | {"time_utc": format_ns(entry.time_ns)},
        "record": rec.model_dump(mode="json"),
        "complete": stored.complete,
        "active_calibration": active_rows,
        "versions_differ": mismatch,
        "last_check": check,
        "unmeasured": unmeasured,
    }

    def human() -> str:
        t_base_obj = rec.T_base_obj.t * 1e3
        lines = [
            f"pick {_shown(rec.pick_id)}  camera {_shown(rec.camera_serial)}  "
            f"{format_ns(rec.time_ns)}",
            f"outcome {rec.outcome.value}  inliers {rec.inliers}  "
            f"rms {rec.reprojection_rms_px if rec.reprojection_rms_px is not None else '-'} px  "
            f"keypoints {len(rec.uv_px)}  frame {rec.frame.encoding or 'none'}"
            + (" (dropped)" if rec.frame.dropped else ""),
            "T_base_obj t = [{:.2f}, {:.2f}, {:.2f}] mm".format(*t_base_obj),
            *(
                []
                if rec.part is None
                else [
                    f"part {_shown(rec.part)}"
                    + (f" (gripper {_shown(rec.gripper)})" if rec.gripper else "")
                ]
            ),
            *(
                []
                if rec.T_base_grasp is None
                else [
                    "T_base_grasp t = [{:.2f}, {:.2f}, {:.2f}] mm".format(*rec.T_base_grasp.t * 1e3)
                ]
            ),
            f"file {_shown(entry.file)} (sequence {entry.sequence}, "
            f"{'complete' if stored.complete else 'INCOMPLETE'})",
            "versions used: "
            + ", ".join(f"{k} v{v}" for k, v in sorted(rec.calibration_versions.items())),
            "active then:   "
            + (", ".join(f"{a['kind']} v{a['version']}" for a in active_rows) or "none"),
        ]
        lines += _unmeasured_lines(unmeasured)
        if mismatch:
            lines.append(
                "WARNING: versions used differ from the registry's: " + ", ".join(mismatch)
            )
        if check is None:
            lines.append("last check before: none")
        else:
            lines.append(
                f"last check before: {check['verdict']} at {format_ns(int(check['finished_ns']))}"
            )
        return "\n".join(lines)

    emit(data, as_json, human)


def _unmeasured_lines(unmeasured: dict[str, dict[str, Any]]) -> list[str]:
    """The warning of a pick made under an imported calibration without measured residuals."""
    if not unmeasured:
        return []
    parts = [
        f"{kind} v{u['version']}" + ("" if u["still_unmeasured"] else " (measured since)")
        for kind, u in sorted(unmeasured.items())
    ]
    return [
        f"WARNING: made under an imported, unmeasured calibration ({Grade.IMPORTED_UNMEASURED}): "
        + ", ".join(parts)
    ]


def _show_removed(
    entry: PickIndexEntry,
    removed: PickFileRemoved,
    active_rows: list[dict[str, Any]],
    check: dict[str, Any] | None,
    unmeasured: dict[str, dict[str, Any]],
    as_json: bool,
) -> None:
    """``review show`` of a pick whose file is gone: what the index knows, then exit 10."""
    data: dict[str, Any] = {
        "index": entry.to_dict() | {"time_utc": format_ns(entry.time_ns)},
        "record": None,
        "complete": False,
        "active_calibration": active_rows,
        "last_check": check,
        "unmeasured": unmeasured,
    } | _removed_json(entry)

    def human() -> str:
        rms = entry.reprojection_rms_px
        lines = [
            f"pick {_shown(entry.pick_id)}  camera {_shown(entry.camera)}  "
            f"{format_ns(entry.time_ns)}",
            f"outcome {_shown(entry.outcome)}  inliers {entry.inliers}  "
            f"rms {'-' if rms is None else f'{rms:.3f}'} px  (from the index)",
            f"NOTE: {removed}",
            "active then:   "
            + (", ".join(f"{a['kind']} v{a['version']}" for a in active_rows) or "none"),
            *_unmeasured_lines(unmeasured),
            "last check before: "
            + (
                "none"
                if check is None
                else f"{check['verdict']} at {format_ns(int(check['finished_ns']))}"
            ),
        ]
        return "\n".join(lines)

    emit(data, as_json, human)
    exit_with(ExitCode.WARN)


@click.command("export")
@click.argument("pick_id")
@camera_opt
@click.option("--out", required=True, type=click.Path(file_okay=False, path_type=Path))
@json_option
@click.pass_obj
def export_cmd(ctx: CliContext, pick_id: str, camera: str | None, out: Path, as_json: bool) -> None:
    """Write frame.png, overlay.png (keypoints, reprojected axes) and record.json to --out."""
    with open_registry(ctx) as reg:
        entry = lookup_pick(reg.engine, pick_id, camera)
    stored = load_pick(entry)
    cal = file_calibration(entry.file, entry.camera)
    result = export_pick(stored, cal, out)
    emit(
        result.to_dict(),
        as_json,
        lambda: (
            f"{out}: {', '.join(result.files)}"
            + ("" if result.frame_stored else " (no frame stored: overlay on black)")
        ),
    )


@click.command("replay")
@click.argument("pick_id")
@camera_opt
@click.option("--hand-eye-version", type=click.IntRange(min=1), default=None)
@click.option("--intrinsics-version", type=click.IntRange(min=1), default=None)
@json_option
@click.pass_obj
def replay_cmd(
    ctx: CliContext,
    pick_id: str,
    camera: str | None,
    hand_eye_version: int | None,
    intrinsics_version: int | None,
    as_json: bool,
) -> None:
    """The pick's base-frame and grasp poses under other calibration versions, and the shift."""
    with open_registry(ctx) as reg:
        entry = lookup_pick(reg.engine, pick_id, camera)
        stored = load_pick(entry)
        lens = file_calibration(entry.file, entry.camera).lens
        X = None
        intr = None
        if hand_eye_version is not None:
            X = hand_eye_version_of(reg, entry.camera, lens, hand_eye_version)
        if intrinsics_version is not None:
            intr = intrinsics_version_of(reg, entry.camera, lens, intrinsics_version)
    rec = stored.record
    result = replay_pick(rec, X=X, intrinsics=intr)
    used = dict(rec.calibration_versions)
    if hand_eye_version is not None:
        used["hand-eye"] = hand_eye_version
    if intrinsics_version is not None:
        used["intrinsics"] = intrinsics_version
    data = {"recorded_versions": rec.calibration_versions, "replay_versions": used}
    data |= result.to_dict()

    def human() -> str:
        lines = [
            f"pick {_shown(rec.pick_id)} ({rec.outcome.value}) replayed with "
            + ", ".join(f"{k} v{v}" for k, v in sorted(used.items()))
            + " (recorded: "
            + ", ".join(f"{k} v{v}" for k, v in sorted(rec.calibration_versions.items()))
            + ")",
            f"object shift: {_mm_deg(result.obj_shift_mm, result.obj_rotation_deg)}",
            f"grasp shift:  {_mm_deg(result.grasp_shift_mm, result.grasp_rotation_deg)}",
            "T_base_grasp t = [{:.2f}, {:.2f}, {:.2f}] mm".format(
                *((result.T_base_grasp or result.T_base_obj).t * 1e3)
            ),
        ]
        if result.pnp_rms_px is not None:
            lines.append(f"re-solved PnP reprojection RMS: {result.pnp_rms_px:.3f} px")
        return "\n".join(lines)

    emit(data, as_json, human)


@click.command("timeline")
@since_opt
@until_opt
@camera_opt
@json_option
@click.pass_obj
def timeline_cmd(
    ctx: CliContext, since: str | None, until: str | None, camera: str | None, as_json: bool
) -> None:
    """Calibration events, checks, alarms and picks, merged in time order."""
    s, u = _window(since, until)
    with open_registry(ctx) as reg:
        events = timeline(reg, since_ns=s, until_ns=u, camera=camera)
    emit(
        [e.to_dict() | {"time_utc": format_ns(e.time_ns)} for e in events],
        as_json,
        lambda: (
            table(
                ["time (UTC)", "kind", "camera", "what"],
                [
                    [format_ns(e.time_ns), e.kind.value, _shown(e.camera), _shown(e.summary)]
                    for e in events
                ],
            )
            if events
            else "nothing in that window"
        ),
    )


@click.command("reindex")
@click.argument("directory", type=click.Path(file_okay=False, exists=True, path_type=Path))
@json_option
@click.pass_obj
def reindex_cmd(ctx: CliContext, directory: Path, as_json: bool) -> None:
    """Rebuild the pick index from the pick-log files in DIRECTORY (adds what is missing)."""
    with open_registry(ctx) as reg, unavailable(reg.engine):
        report = reindex(reg.engine, directory)

    def human() -> str:
        lines = [
            f"{directory}: {report.files} files, {report.picks} picks: {report.inserted} added, "
            f"{report.already} already indexed, {len(report.duplicates)} duplicates"
        ]
        if report.marked_missing or report.unmarked:
            lines.append(
                f"rows of files gone, marked now: {report.marked_missing}; rows of files there "
                f"again, unmarked: {report.unmarked}"
            )
        lines += [f"duplicate: {_shown(d)}" for d in report.duplicates]
        lines += [f"skipped: {_shown(p)}" for p in report.problems]
        return "\n".join(lines)

    emit(report.to_dict(), as_json, human)
