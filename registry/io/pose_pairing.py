"""Which pose belongs to which image: by name, by index, or in order.

- **By name** (a pose table's image-name column, or a pose directory whose files are named after
  the images): a key matches the image with that file name (``000.png``); a key without an
  extension matches by stem (``000`` or ``000.txt`` for ``000.png``); directories in a key
  (``images/000.png``, ``C:\\run\\000.png``) only serve to tell apart images of the same name.
- **By index** (an index column): index ``i`` matches the image whose name's last number is
  ``i`` (``view_003.png`` for 3).
- **In order** (no key column, a timestamp column, or pose files not named after any image):
  the i-th pose with the i-th image in natural order; a timestamp column must then increase.

Every image must get exactly one pose and every pose an image; otherwise
:class:`UnmatchedPoses` names the images without a pose and the poses without an image.
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from datetime import datetime
from enum import StrEnum
from pathlib import Path, PurePath

from registry.errors import InvalidPoseFormat
from registry.io.images import IMAGE_SUFFIXES
from registry.io.pose_table import KeyKind, PoseTable

__all__ = [
    "Pairing",
    "UnmatchedPoses",
    "check_time_order",
    "order_for_dir",
    "order_for_table",
    "pair_by_index",
    "pair_by_name",
    "pair_in_order",
]

_SHOWN = 8


def _names(items: Sequence[str]) -> str:
    shown = ", ".join(items[:_SHOWN])
    return shown + (f" and {len(items) - _SHOWN} more" if len(items) > _SHOWN else "")


class UnmatchedPoses(InvalidPoseFormat):
    """Poses and images that do not pair one-to-one; both lists name what is left over."""

    def __init__(
        self, source: str, how: str, images_without_pose: list[str], poses_without_image: list[str]
    ) -> None:
        self.source = source
        self.images_without_pose = list(images_without_pose)
        self.poses_without_image = list(poses_without_image)
        parts = []
        if images_without_pose:
            parts.append(f"images without a pose: {_names(images_without_pose)}")
        if poses_without_image:
            parts.append(f"poses without an image: {_names(poses_without_image)}")
        super().__init__(f"{source}: poses do not pair with the images {how}; {'; '.join(parts)}")


def _parts(key: str) -> tuple[str, ...]:
    """A key's path components (``/`` and ``\\`` both separate), without ``.`` and empty parts."""
    return tuple(p for p in re.split(r"[\\/]+", key.strip()) if p not in ("", "."))


def _match(
    key: str,
    images: Sequence[Path],
    by_name: dict[str, list[int]],
    by_stem: dict[str, list[int]],
) -> list[int]:
    parts = _parts(key)
    if not parts:
        return []
    base = parts[-1]
    found = by_name.get(base, [])
    if not found and PurePath(base).suffix.lower() not in IMAGE_SUFFIXES:
        found = by_stem.get(base, [])  # "000" for 000.png; another image type is another file
    if len(found) > 1 and len(parts) > 1:  # same file name in several folders: use the folders
        deeper = [i for i in found if _tail(images[i], len(parts)) == parts[:-1]]
        found = deeper or found
    return found


def _tail(image: Path, n: int) -> tuple[str, ...]:
    """The ``n - 1`` folders holding ``image`` (innermost last)."""
    return image.parts[-n:-1]


def pair_by_name(source: str, keys: Sequence[str], images: Sequence[Path]) -> list[int]:
    """``order[i]`` is the index into ``keys`` of image ``i``'s pose (see the module docstring)."""
    by_name: dict[str, list[int]] = {}
    by_stem: dict[str, list[int]] = {}
    for i, p in enumerate(images):
        by_name.setdefault(p.name, []).append(i)
        by_stem.setdefault(p.stem, []).append(i)
    owner: dict[int, int] = {}
    orphans: list[str] = []
    for k, key in enumerate(keys):
        found = _match(key, images, by_name, by_stem)
        if len(found) > 1:
            raise InvalidPoseFormat(
                f"{source}: pose {key!r} matches {len(found)} images "
                f"({_names([str(images[i]) for i in found])}): give the folder in its name"
            )
        if not found:
            orphans.append(key)
            continue
        if found[0] in owner:
            raise InvalidPoseFormat(
                f"{source}: image {images[found[0]].name} has two poses "
                f"({keys[owner[found[0]]]!r} and {key!r}): expected one pose per image"
            )
        owner[found[0]] = k
    lonely = [p.name for i, p in enumerate(images) if i not in owner]
    if lonely or orphans:
        raise UnmatchedPoses(source, "by name", lonely, orphans)
    return [owner[i] for i in range(len(images))]


def _last_number(name: str) -> int | None:
    numbers = re.findall(r"\d+", PurePath(name).stem)
    return int(numbers[-1]) if numbers else None


def pair_by_index(source: str, keys: Sequence[str], images: Sequence[Path]) -> list[int]:
    """Pair index ``i`` with the image whose name's last number is ``i``; ``keys`` are the
    indices as written."""
    numbered: dict[int, int] = {}
    for i, p in enumerate(images):
        n = _last_number(p.name)
        if n is None:
            raise InvalidPoseFormat(
                f"{source}: poses are keyed by index, but image {p.name} has no number in its "
                "name to pair with"
            )
        if n in numbered:
            raise InvalidPoseFormat(
                f"{source}: poses are keyed by index, but images {images[numbered[n]].name} and "
                f"{p.name} both carry the number {n}"
            )
        numbered[n] = i
    owner: dict[int, int] = {}
    orphans: list[str] = []
    for k, key in enumerate(keys):
        value = _index(source, key)
        if value not in numbered:
            orphans.append(f"index {key}")
            continue
        if numbered[value] in owner:
            raise InvalidPoseFormat(
                f"{source}: index {key} appears twice: expected one pose per image"
            )
        owner[numbered[value]] = k
    lonely = [p.name for i, p in enumerate(images) if i not in owner]
    if lonely or orphans:
        raise UnmatchedPoses(
            source, "by index (the last number in each image's name)", lonely, orphans
        )
    return [owner[i] for i in range(len(images))]


def _index(source: str, key: str) -> int:
    try:
        value = float(key)
    except ValueError:
        value = float("nan")
    if not value.is_integer() or value < 0:
        raise InvalidPoseFormat(f"{source}: index {key!r} is not a non-negative whole number")
    return int(value)


def pair_in_order(
    source: str, n_poses: int, images: Sequence[Path], what: str = "poses in"
) -> list[int]:
    """The i-th pose for the i-th image; counts must agree. In order, which image lacks a pose
    cannot be told: the error says how to pair by name instead."""
    if n_poses != len(images):
        how = (
            "name each pose file after its image (000.txt for 000.png)"
            if what == "pose files in"
            else "add a column naming each row's image (image,x,y,z,...)"
        )
        raise InvalidPoseFormat(
            f"{len(images)} images but {n_poses} {what} {source}: expected one pose per image, "
            f"in the images' natural order; to find which is missing, {how} and they pair by name"
        )
    return list(range(n_poses))


def check_time_order(source: str, stamps: Sequence[tuple[int, str]]) -> None:
    """Rows keyed by time pair with images in order, so their times must not go backwards;
    ``stamps`` are (line, timestamp as written)."""
    previous: tuple[int, float] | None = None
    for line, text in stamps:
        value = _time_value(source, line, text)
        if previous is not None and value < previous[1]:
            raise InvalidPoseFormat(
                f"{source}:{line}: timestamp {text} is earlier than line {previous[0]}'s: rows "
                "keyed by time pair with the images in order, so they must be in recording order"
            )
        previous = (line, value)


def _time_value(source: str, line: int, text: str) -> float:
    try:
        return float(text)
    except ValueError:
        pass
    try:
        return datetime.fromisoformat(text.strip()).timestamp()
    except ValueError:
        raise InvalidPoseFormat(
            f"{source}:{line}: timestamp {text!r} is neither a number nor an ISO 8601 time"
        ) from None


class Pairing(StrEnum):
    """How poses were paired with images (reported with the solve)."""

    BY_NAME = "by name"
    BY_INDEX = "by index"
    IN_ORDER = "in order"


def order_for_table(table: PoseTable, images: Sequence[Path]) -> tuple[list[int], Pairing]:
    """``order[i]``: the row of ``table`` that holds image ``i``'s pose (module docstring)."""
    keys = [r.key or "" for r in table.rows]
    if table.key_kind is KeyKind.NAME:
        return pair_by_name(table.source, keys, images), Pairing.BY_NAME
    if table.key_kind is KeyKind.INDEX:
        return pair_by_index(table.source, keys, images), Pairing.BY_INDEX
    if table.key_kind is KeyKind.TIME:
        check_time_order(table.source, [(r.line, r.key or "") for r in table.rows])
    return pair_in_order(table.source, len(table.rows), images), Pairing.IN_ORDER


def order_for_dir(
    directory: Path, files: Sequence[Path], images: Sequence[Path]
) -> tuple[list[int], Pairing]:
    """``order[i]``: the pose file of image ``i``: by name when any file is named after an
    image (``000.txt`` or ``000.png.txt`` for ``000.png``), else in natural order."""
    names = {p.name for p in images} | {p.stem for p in images}
    stems = [f.stem for f in files]
    if any(s in names for s in stems):
        return pair_by_name(str(directory), stems, images), Pairing.BY_NAME
    return pair_in_order(str(directory), len(files), images, "pose files in"), Pairing.IN_ORDER
