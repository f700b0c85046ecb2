"""Where a report's numbers come from: when, by which software, from which data and versions.

A report attached to an acceptance document is read long after the solve; without this block
nobody can tell which dataset, which OpenCV, or which registered intrinsics it describes.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import UTC, datetime

from registry.artefacts import ArtefactVersion
from registry.report.html import HtmlReport

__all__ = ["ReportProvenance", "add_provenance", "iso_utc", "provenance_of_version"]


def iso_utc(time_ns: int) -> str:
    """``time_ns`` (ns since the Unix epoch) as ISO 8601 UTC, e.g. ``2026-12-16T17:30:05Z``."""
    t = datetime.fromtimestamp(time_ns // 1_000_000_000, tz=UTC)
    return t.strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True)
class ReportProvenance:
    """The provenance rows of a report.

    ``versions`` are (what, which) pairs of registry versions involved, e.g.
    ``("intrinsics solved with", "v3 of C1/L1")`` or ``("registered as", "hand-eye v2, active")``.
    """

    created_ns: int
    software: str
    opencv: str
    camera: str
    lens: str
    target: str
    dataset_hash: str
    versions: tuple[tuple[str, str], ...] = ()

    def rows(self) -> list[list[str]]:
        return [
            ["report date (UTC)", iso_utc(self.created_ns)],
            ["software", self.software],
            ["OpenCV", self.opencv],
            ["camera / lens", f"{self.camera} / {self.lens}"],
            ["target", self.target],
            ["dataset hash", self.dataset_hash],
            *([what, which] for what, which in self.versions),
        ]


def add_provenance(report: HtmlReport, provenance: ReportProvenance) -> None:
    """Append the provenance table to ``report``."""
    report.heading("Provenance")
    report.table(["item", "value"], provenance.rows())


def provenance_of_version(version: ArtefactVersion, target: str, now_ns: int) -> ReportProvenance:
    """The provenance of a report on the registered ``version``: the software, OpenCV and
    dataset recorded with it, its lineage and itself; dated ``now_ns``."""
    p, key = version.provenance, version.key
    rows: list[tuple[str, str]] = []
    lineage = version.artefact.lineage
    if lineage is not None and lineage.intrinsics_version is not None:
        rows.append(("intrinsics solved with", f"intrinsics version {lineage.intrinsics_version}"))
    if lineage is not None and lineage.hand_eye_version is not None:
        rows.append(("hand-eye measured through", f"hand-eye version {lineage.hand_eye_version}"))
    short = version.content_hash.removeprefix("sha256:")[:12]
    rows.append(
        (
            "registered as",
            f"{key.kind.value} version {version.version} {short} ({version.status.value})",
        )
    )
    return ReportProvenance(
        created_ns=now_ns,
        software=p.software_version,
        opencv=p.opencv_version,
        camera=key.camera,
        lens=key.lens,
        target=target,
        dataset_hash=p.dataset_hash or "none recorded",
        versions=tuple(rows),
    )
