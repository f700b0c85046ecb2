"""Find picks through the index and read them back from their MCAP files.

:func:`lookup_pick` reads one index row (camera, pick id: the unique key); :func:`load_pick`
opens the indexed file and seeks to the pick by its capture time through the chunk index (only
the chunk(s) at that time are read, never the whole file: :mod:`monitor.review.seek`), then
selects it by its sequence.
:func:`file_calibration` reads the calibration set recorded at the start of that file.
"""

from __future__ import annotations

import contextlib
import json
import struct
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

import numpy as np
from mcap.exceptions import McapError
from mcap.reader import NonSeekingReader
from sqlalchemy import Engine, Row, select

from monitor.picklog.calibration import CalibrationSet, GraspOffset, RosDistortionModel
from monitor.picklog.errors import CorruptMcapFile, PickFileRemoved, PickNotFound
from monitor.picklog.pick_rows import PickIndexEntry, list_picks, lookup_pick
from monitor.picklog.pickfile import ACTIVE_SUFFIX
from monitor.picklog.reader import StoredPick, read_picks
from monitor.review.seek import read_attachment, seek_pick
from registry.core.frames import FramedTransform
from registry.db.engine import unavailable
from registry.db.monitor_tables import checks
from registry.errors import InvalidInput

__all__ = [
    "file_calibration",
    "file_removed_note",
    "last_check_before",
    "list_picks",
    "load_pick",
    "lookup_pick",
]


def _existing(path: Path) -> Path:
    """The file as indexed, or its ``.mcap.active`` name while it is still being written."""
    if path.exists():
        return path
    active = path.with_name(path.name.removesuffix(".mcap") + ACTIVE_SUFFIX)
    if active.exists():
        return active
    raise CorruptMcapFile(str(path), "the indexed pick-log file does not exist (moved or deleted?)")


def file_removed_note(entry: PickIndexEntry) -> PickFileRemoved | None:
    """Why ``entry``'s file is gone (its mark in the index), or ``None`` while it is there."""
    if entry.file_removed_ns is None or entry.file_removed_by is None:
        return None
    when = datetime.fromtimestamp(entry.file_removed_ns / 1e9, UTC)
    return PickFileRemoved(
        entry.pick_id, str(entry.file), entry.file_removed_by.value, when.strftime("%Y-%m-%d")
    )


def load_pick(entry: PickIndexEntry) -> StoredPick:
    """The stored pick at ``entry``: one seek through the chunk index to its capture time.
    Raises :class:`PickFileRemoved` for a row whose file is marked gone."""
    removed = file_removed_note(entry)
    if removed is not None:
        raise removed
    path = _existing(entry.file)
    try:
        found = seek_pick(path, entry.time_ns, entry.sequence)
    except LookupError:
        found = None
    else:
        if found is None:  # no summary (still being written, torn) or compressed: the library
            found = next(
                (
                    p
                    for p in read_picks(path, entry.time_ns, entry.time_ns + 1)
                    if p.sequence == entry.sequence
                ),
                None,
            )
    if found is not None and found.record.pick_id == entry.pick_id:
        return found
    raise PickNotFound(
        entry.pick_id, f"in {path} at sequence {entry.sequence} (the index does not match the file)"
    )


def _model(name: str) -> RosDistortionModel:
    try:
        return RosDistortionModel(name)
    except ValueError:
        raise InvalidInput(f"unknown distortion model {name!r} in the pick-log file") from None


def file_calibration(path: Path, camera: str) -> CalibrationSet:
    """The calibration set of ``camera`` recorded at the start of the pick-log file ``path``."""
    path = _existing(path)
    name = f"calibration/{camera}.json"
    data = read_attachment(path, name)
    if data is None:
        try:
            with open(path, "rb") as f:  # no summary: scan from the start (the header has it)
                data = next(
                    (a.data for a in NonSeekingReader(f).iter_attachments() if a.name == name),
                    None,
                )
        except (McapError, EOFError, struct.error, ValueError) as exc:
            raise CorruptMcapFile(str(path), f"attachments do not parse ({exc})") from exc
    if data is None:
        raise CorruptMcapFile(str(path), f"no calibration attachment {name!r}")
    try:
        d = json.loads(data)
        grasp = d.get("T_obj_grasp")
        return CalibrationSet(
            camera_serial=d["camera_serial"],
            K=np.array(d["K"], dtype=np.float64),
            distortion=np.array(d["distortion"], dtype=np.float64),
            image_size_px=(int(d["image_size_px"][0]), int(d["image_size_px"][1])),
            hand_eye=FramedTransform.from_dict(d["hand_eye"]),
            versions={str(k): int(v) for k, v in d["versions"].items()},
            model=_model(d["distortion_model"]),
            T_obj_grasp=None if grasp is None else FramedTransform.from_dict(grasp),
            lens=str(d.get("lens", "")),
            grasps=tuple(GraspOffset.from_dict(g) for g in d.get("grasps", [])),
        )
    except (KeyError, TypeError, ValueError) as exc:
        raise CorruptMcapFile(str(path), f"calibration attachment {name!r}: {exc}") from exc


def last_check_before(engine: Engine, camera: str, t_ns: int) -> dict[str, Any] | None:
    """The last fiducial check of ``camera`` finished at or before ``t_ns``, or ``None``."""
    query = (
        select(checks)
        .where(checks.c.camera == camera, checks.c.finished_ns <= t_ns)
        .order_by(checks.c.finished_ns.desc())
        .limit(1)
    )
    with unavailable(engine), engine.connect() as conn:
        row = conn.execute(query).first()
    return None if row is None else check_dict(row)


def check_dict(row: Row[Any]) -> dict[str, Any]:
    """A ``checks`` row as JSON-ready fields (``detail`` parsed)."""
    out = dict(row._mapping)
    with contextlib.suppress(ValueError):  # else keep the text as stored
        out["detail"] = json.loads(out.get("detail") or "{}")
    return out
