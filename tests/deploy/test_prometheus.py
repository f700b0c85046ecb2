"""Prometheus scrape config and alert rules, checked by the real promtool (Debian 2.42).

Beyond ``promtool test rules`` passing, each alert is mutated twice to prove its tests can fail:
made never to fire (its firing case must fail) and loosened to fire whenever its series exist
(its quiet case must fail). Each mutation has its own directory and test file, all run by one
promtool invocation whose per-file results are read back.
"""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import pytest
import yaml
from prometheus_client import CollectorRegistry

from monitor.check.metrics import PICK_LOG_METRICS, MonitorMetrics, RestoredCheck
from monitor.picklog.metrics import PickLogMetrics
from registry.core.drift import DriftThresholds, Verdict
from tests.conftest import REPO, require_service
from tests.docs.markdown import anchors, headings

DEPLOY = REPO / "deploy" / "prometheus"
ALERTS = DEPLOY / "alerts.yml"
RUNBOOKS = REPO / "docs" / "runbooks.md"
REQUIRED = {
    "CalwatchDriftWarn",
    "CalwatchDriftAlarm",
    "CalwatchCheckFailing",
    "CalwatchCheckOverdue",
    "CalwatchUncommissioned",
    "CalwatchCalibrationStale",
    "CalwatchCalibrationProvisional",
    "CalwatchPickLogDroppingFrames",
    "CalwatchPickLogLosingPicks",
    "CalwatchPickLogNearBudget",
    "CalwatchDaemonDown",
    "CalwatchDaemonAbsent",
}
LOOSENED = {
    # near the budget is normal for retention by size: only a short budget (or over) is news
    "CalwatchPickLogNearBudget": (
        "calwatch_pick_log_used_bytes > 0.9 * calwatch_pick_log_budget_bytes"
    ),
    "CalwatchDriftWarn": 'calwatch_check_verdict{verdict="warn"} >= 0',
    "CalwatchDriftAlarm": 'calwatch_check_verdict{verdict="alarm"} >= 0',
    "CalwatchCheckFailing": 'calwatch_check_verdict{verdict="failed"} >= 0',
    "CalwatchUncommissioned": 'calwatch_check_verdict{verdict="uncommissioned"} >= 0',
    "CalwatchCheckOverdue": "time() - calwatch_last_successful_check_timestamp_seconds >= 0",
    "CalwatchCalibrationStale": "calwatch_calibration_info >= 0",
    "CalwatchCalibrationProvisional": "calwatch_calibration_info >= 0",
    "CalwatchPickLogDroppingFrames": (
        "sum by (job, instance) ((calwatch_pick_frames_dropped_total unless"
        " calwatch_pick_frames_dropped_total offset 10m)"
        " or increase(calwatch_pick_frames_dropped_total[10m])) >= 0"
    ),
    "CalwatchPickLogLosingPicks": (
        "sum by (job, instance) ((calwatch_picks_dropped_total unless"
        " calwatch_picks_dropped_total offset 10m)"
        " or increase(calwatch_picks_dropped_total[10m])) >= 0"
        " or sum by (job, instance) ((calwatch_pick_log_write_errors_total unless"
        " calwatch_pick_log_write_errors_total offset 10m)"
        " or increase(calwatch_pick_log_write_errors_total[10m])) >= 0"
    ),
    "CalwatchDaemonDown": 'up{job="calwatch"} >= 0',
    "CalwatchDaemonAbsent": 'absent(calwatch_no_such_series{job="calwatch"})',
}


@pytest.fixture(scope="module")
def promtool() -> str:
    path = shutil.which("promtool")
    require_service(path is not None, "promtool not installed (Debian package prometheus)")
    assert path is not None
    return path


def run(
    promtool: str, *args: str, cwd: Path = DEPLOY, timeout: float = 120
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [promtool, *args], cwd=cwd, capture_output=True, text=True, timeout=timeout, check=False
    )


def rules() -> list[dict]:
    data = yaml.safe_load(ALERTS.read_text())
    return [r for g in data["groups"] for r in g["rules"] if "alert" in r]


def test_promtool_check_rules(promtool: str) -> None:
    res = run(promtool, "check", "rules", "alerts.yml")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"SUCCESS: {len(rules())} rules found" in res.stdout


def test_promtool_check_config(promtool: str) -> None:
    res = run(promtool, "check", "config", "prometheus.yml")
    assert res.returncode == 0, res.stdout + res.stderr
    cfg = yaml.safe_load((DEPLOY / "prometheus.yml").read_text())
    assert [j["job_name"] for j in cfg["scrape_configs"]] == ["calwatch"]


def test_promtool_test_rules(promtool: str) -> None:
    res = run(promtool, "test", "rules", "alerts_test.yml")
    assert res.returncode == 0, res.stdout + res.stderr


def asserted_alerts(group: dict) -> set[str]:
    return {t["alertname"] for t in group.get("alert_rule_test", [])}


def mutated(directory: Path, alert: str, expr: str) -> Path:
    """``directory`` with ``alert``'s rule, its expression replaced by ``expr``, and the rule
    tests that assert ``alert``. The other rules and test groups are left out: no rule reads
    ``ALERTS`` or a recording rule (checked in :func:`mutation_results`), so a change of
    ``alert``'s expression changes only ``alert``'s results, and promtool evaluates every rule
    at every minute of every group (one group spans 3 days: most of its time). Returns the test
    file."""
    directory.mkdir(parents=True)
    data = yaml.safe_load(ALERTS.read_text())
    for g in data["groups"]:
        g["rules"] = [r for r in g["rules"] if r.get("alert") == alert]
        for r in g["rules"]:
            r["expr"] = expr
    data["groups"] = [g for g in data["groups"] if g["rules"]]
    (directory / "alerts.yml").write_text(yaml.safe_dump(data, sort_keys=False))
    tests = yaml.safe_load((DEPLOY / "alerts_test.yml").read_text())
    tests["tests"] = [g for g in tests["tests"] if alert in asserted_alerts(g)]
    for g in tests["tests"]:
        g["alert_rule_test"] = [t for t in g["alert_rule_test"] if t["alertname"] == alert]
    assert tests["tests"], f"{alert}: no rule test asserts it"
    (directory / "alerts_test.yml").write_text(yaml.safe_dump(tests, sort_keys=False))
    return directory / "alerts_test.yml"


def promtool_test_each(promtool: str, files: list[Path], cwd: Path) -> dict[Path, bool]:
    """Whether each rule-test file passes, from one ``promtool test rules`` run over all of
    them: promtool prints ``Unit Testing:  <file>`` for each, followed by ``SUCCESS`` on
    stdout when it passes (its failures go to stderr)."""
    args = [str(f.relative_to(cwd)) for f in files]
    res = run(promtool, "test", "rules", *args, cwd=cwd, timeout=60 + 10 * len(files))
    blocks = res.stdout.split("Unit Testing:  ")[1:]
    passed = {}
    for block in blocks:
        name, _, rest = block.partition("\n")
        passed[cwd / name.strip()] = "SUCCESS" in rest
    assert set(passed) == set(files), res.stdout + res.stderr
    assert (res.returncode == 0) == all(passed.values()), res.stdout + res.stderr
    return passed


MUTATIONS = {
    **{(a, "never"): "vector(0) > 1" for a in REQUIRED},
    **{(a, "loose"): LOOSENED[a] for a in REQUIRED},
}
"""Each alert made never to fire (its firing case must fail) and loosened to fire whenever its
series exist (its quiet case must fail)."""

COUNTER_ALERTS_BEFORE_ISSUE_12 = {
    "CalwatchPickLogDroppingFrames": (
        "sum by (job, instance) (increase(calwatch_pick_frames_dropped_total[10m])) > 0"
    ),
    "CalwatchPickLogLosingPicks": (  # the first-increment-blind form, never shipped
        "sum by (job, instance) (increase(calwatch_picks_dropped_total[10m])) > 0"
        " or sum by (job, instance) (increase(calwatch_pick_log_write_errors_total[10m])) > 0"
    ),
}


@pytest.fixture(scope="module")
def mutation_results(
    promtool: str, tmp_path_factory: pytest.TempPathFactory
) -> dict[tuple[str, str], bool]:
    """Whether the rule tests still pass with each mutation (of :data:`MUTATIONS` and
    :data:`COUNTER_ALERTS_BEFORE_ISSUE_12`, kind ``before_issue_12``), each in its own
    directory, all in one promtool run; with each alert's reduced rule tests unmutated (kind
    ``unmutated``) as the control that must pass."""
    data = yaml.safe_load(ALERTS.read_text())
    assert not any("record" in r for g in data["groups"] for r in g["rules"])
    assert not any("ALERTS" in r["expr"] for r in rules())
    root = tmp_path_factory.mktemp("mutations")
    cases = {
        **{(a, "unmutated"): e for a, e in rules_by_name().items()},
        **MUTATIONS,
        **{(a, "before_issue_12"): e for a, e in COUNTER_ALERTS_BEFORE_ISSUE_12.items()},
    }
    files = {k: mutated(root / k[1] / k[0], k[0], expr) for k, expr in cases.items()}
    passed = promtool_test_each(promtool, list(files.values()), root)
    return {k: passed[f] for k, f in files.items()}


@pytest.mark.parametrize("alert", sorted(REQUIRED))
def test_each_alert_has_a_firing_and_a_quiet_case(
    mutation_results: dict[tuple[str, str], bool], alert: str
) -> None:
    assert mutation_results[alert, "unmutated"], f"{alert}: its own rule tests fail unmutated"
    assert not mutation_results[alert, "never"], f"{alert}: no test notices when it never fires"
    assert not mutation_results[alert, "loose"], (
        f"{alert}: no test notices when it fires too eagerly"
    )


@pytest.mark.parametrize("alert", sorted(COUNTER_ALERTS_BEFORE_ISSUE_12))
def test_counter_alerts_are_tested_from_an_absent_series(
    mutation_results: dict[tuple[str, str], bool], alert: str
) -> None:
    """The rule as shipped before issue 12 (``increase()`` alone) must fail the rule tests: they
    include series that appear with their first increment, as the real exporter's do."""
    assert not mutation_results[alert, "before_issue_12"], (
        f"{alert}: no test starts from an absent counter series"
    )


def rules_by_name() -> dict[str, str]:
    return {r["alert"]: r["expr"] for r in rules()}


def test_every_counter_alert_counts_a_series_first_increment() -> None:
    """Each alert over a counter (``*_total``) also counts series absent a window ago
    (``x unless x offset W``), which ``increase()`` alone misses; and each is in the list above
    whose pre-fix form the rule tests must reject."""
    for r in rules():
        for counter in sorted(set(re.findall(r"\b(calwatch_[a-z_]+_total)\b", r["expr"]))):
            pattern = rf"{counter}\s+unless\s+{counter}\s+offset\s+\d+[smh]"
            assert re.search(pattern, r["expr"]), f"{r['alert']}: {counter} from its first sample"
            assert r["alert"] in COUNTER_ALERTS_BEFORE_ISSUE_12, r["alert"]


def test_every_alert_is_documented_and_has_a_runbook() -> None:
    """Each alert's ``runbook`` is ``docs/runbooks.md#<alert in lowercase>``, a heading there."""
    assert RUNBOOKS.is_file() and "runbooks" in anchors(RUNBOOKS)
    names = set()
    for r in rules():
        names.add(r["alert"])
        assert r["labels"]["severity"] in {"critical", "warning", "info"}, r["alert"]
        ann = r["annotations"]
        assert ann["summary"] and ann["description"], r["alert"]
        path, _, anchor = ann["runbook"].partition("#")
        assert path == RUNBOOKS.relative_to(REPO).as_posix(), ann["runbook"]
        assert anchor == r["alert"].lower(), ann["runbook"]
        assert anchor in anchors(RUNBOOKS), f"docs/runbooks.md has no heading for {r['alert']}"
    assert names == REQUIRED


def test_every_runbook_is_an_alert() -> None:
    """No runbook outlives its alert (a renamed alert leaves no orphan section)."""
    alerts = {r["alert"] for r in rules()}
    sections = {h for h in headings(RUNBOOKS) if h.startswith("Calwatch")}
    assert sections == alerts, sections ^ alerts


def test_alerts_reference_only_metrics_that_exist() -> None:
    reg = CollectorRegistry()
    m = MonitorMetrics(reg, version="0", opencv="0", python="0")
    m.configure_camera("c", interval_s=3600, thresholds=DriftThresholds())
    m.restore("c", RestoredCheck(Verdict.OK, 0), 0)
    m.calibration_info.labels("intrinsics", "c", "l", "", "1", "false", "false").set(1)
    for name in ("translation", "rotation"):
        getattr(m, name).labels("c").set(0)
    exported = {s.name for fam in reg.collect() for s in fam.samples}
    picklog = CollectorRegistry()
    PickLogMetrics(picklog, cameras=["c"])
    picklog_exported = {s.name for fam in picklog.collect() for s in fam.samples}
    assert set(PICK_LOG_METRICS) <= picklog_exported, set(PICK_LOG_METRICS) - picklog_exported
    known = exported | set(PICK_LOG_METRICS) | {"up"}
    for r in rules():
        used = set(re.findall(r"\b(calwatch_[a-z_]+|up)\b", r["expr"]))
        for desc in (r["annotations"]["description"],):
            used |= set(re.findall(r"\b(calwatch_[a-z_]+)\{", desc))
        missing = used - known
        assert not missing, f"{r['alert']} uses unknown metrics {missing}"
