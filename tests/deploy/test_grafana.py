"""The provisioned Grafana dashboard, validated offline (Grafana cannot be installed here).

Every panel query is checked three ways with real parts: promtool parses it (one recording rule
per query, ``promtool check rules``); every metric it names exists in the exposition of a real
``MonitorMetrics``/``PickLogMetrics``/daemon registry; and, evaluated by ``promtool test rules``
over series built from that exposition, it returns data (so a wrong label value or a filter that
matches nothing is caught, not only a syntax error).
"""

from __future__ import annotations

import json
import re
import shutil
import subprocess
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml
from prometheus_client import CollectorRegistry, Gauge, generate_latest
from prometheus_client.parser import text_string_to_metric_families

from monitor.metrics import CalibrationInfo, MonitorMetrics, RestoredCheck
from monitor.picklog.metrics import DropReason, PickLogMetrics
from registry.core.drift import DriftThresholds, NoiseFloor, Verdict
from tests.conftest import REPO, require_service

GRAFANA = REPO / "deploy" / "grafana"
DASHBOARD = GRAFANA / "calwatch-dashboard.json"
CAMERA = "CAM-0001"
# Concrete values for Grafana's variables, as Grafana would interpolate them.
SUBSTITUTIONS = {
    "$__rate_interval": "2m",
    "$__interval": "1m",
    "$__range": "10m",
    "$camera": CAMERA,
}
PROMQL_WORDS = {
    "by", "without", "on", "ignoring", "group_left", "group_right", "bool", "and", "or",
    "unless", "offset", "inf", "nan",
}  # fmt: skip


def dashboard() -> dict[str, Any]:
    data: dict[str, Any] = json.loads(DASHBOARD.read_text())
    return data


def all_panels(panels: list[dict[str, Any]]) -> Iterator[dict[str, Any]]:
    for p in panels:
        yield p
        yield from all_panels(p.get("panels", []))


def query_panels() -> list[dict[str, Any]]:
    return [p for p in all_panels(dashboard()["panels"]) if p["type"] != "row"]


def concrete(expr: str) -> str:
    for var, value in SUBSTITUTIONS.items():
        expr = expr.replace(var, value)
    assert "$" not in expr, f"unsubstituted Grafana variable in {expr!r}"
    return expr


def expressions(panels: list[dict[str, Any]] | None = None) -> list[tuple[str, str]]:
    """(panel title / refId, concrete PromQL) of every target."""
    return [
        (f"{p['title']} / {t['refId']}", concrete(t["expr"]))
        for p in (query_panels() if panels is None else panels)
        for t in p["targets"]
    ]


def metric_names(expr: str) -> set[str]:
    """The metric names a PromQL expression selects (functions, keywords, labels removed)."""
    s = re.sub(r'"(?:[^"\\]|\\.)*"', '""', expr)  # string literals
    s = re.sub(r"\{[^}]*\}", " ", s)  # label matchers
    s = re.sub(r"\[[^\]]*\]", " ", s)  # range selectors
    s = re.sub(r"\b(by|without|on|ignoring|group_left|group_right)\s*\([^)]*\)", " ", s)
    names = set()
    for m in re.finditer(r"(?<![\w.])([a-zA-Z_:][\w:]*)\b(\s*\()?", s):
        word, call = m.group(1), m.group(2)
        if call or word.lower() in PROMQL_WORDS:
            continue
        names.add(word)
    return names


def live_registry() -> CollectorRegistry:
    """A registry in the state of a daemon that has checked one camera and logged picks."""
    reg = CollectorRegistry()
    m = MonitorMetrics(reg, version="0.1.0", opencv="5.1.0", python="3.11")
    floor = NoiseFloor(
        translation_worst_m=2e-4,
        translation_best_m=3e-5,
        rotation_worst_rad=3e-4,
        rotation_best_rad=1e-4,
        translation_sigma_m=5e-5,
        rotation_sigma_rad=8e-5,
    )
    m.configure_camera(CAMERA, interval_s=8 * 3600, thresholds=DriftThresholds(), floor=floor)
    m.restore(
        CAMERA,
        RestoredCheck(Verdict.WARN, 1_700_000_000 * 10**9, translation_m=6e-4, rotation_rad=2e-4),
        1_700_000_000 * 10**9,
    )
    m.reprojection.labels(CAMERA).set(0.21)
    m.duration.labels(CAMERA).observe(0.4)
    m.set_calibrations(
        [
            CalibrationInfo("intrinsics", CAMERA, "8mm", "3", stale=False),
            CalibrationInfo("hand_eye", CAMERA, "8mm", "2", stale=True),
        ]
    )
    picks = PickLogMetrics(reg)
    picks.picks_logged.labels(CAMERA).inc(40)
    picks.frames_dropped.labels(CAMERA, DropReason.OVERLOAD.value).inc(2)
    picks.picks_dropped.labels(CAMERA, DropReason.WRITE_ERROR.value).inc()
    picks.write_errors.inc()
    picks.queue_depth.set(3)
    # Defined by the daemon's state (monitor/daemon_state.py) on the same registry.
    Gauge("calwatch_registry_database_up", "registry database answers", registry=reg).set(1)
    return reg


def exposition_samples() -> list[tuple[str, dict[str, str], float, bool]]:
    """(name, labels, value, monotonic) of every sample; monotonic for counter and histogram
    samples (not their ``_created`` time), which grow in the rule test."""
    text = generate_latest(live_registry()).decode()
    return [
        (s.name, dict(s.labels), s.value,
         fam.type in {"counter", "histogram"} and not s.name.endswith("_created"))
        for fam in text_string_to_metric_families(text)
        for s in fam.samples
    ]  # fmt: skip


def series_name(name: str, labels: dict[str, str]) -> str:
    body = ",".join(f"{k}={json.dumps(v)}" for k, v in sorted(labels.items()))
    return f"{name}{{{body}}}"


@pytest.fixture(scope="module")
def promtool() -> str:
    path = shutil.which("promtool")
    require_service(path is not None, "promtool not installed (Debian package prometheus)")
    assert path is not None
    return path


def run(promtool: str, cwd: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [promtool, *args], cwd=cwd, capture_output=True, text=True, timeout=60, check=False
    )


def write_rules(path: Path, exprs: list[tuple[str, str]]) -> list[str]:
    records = [f"calwatch_grafana:q{i}" for i in range(len(exprs))]
    rules = [{"record": r, "expr": e} for r, (_, e) in zip(records, exprs, strict=True)]
    path.write_text(yaml.safe_dump({"groups": [{"name": "grafana", "rules": rules}]}))
    return records


# --- structure ------------------------------------------------------------------------------


def test_dashboard_parses_with_stable_uid_and_variables() -> None:
    d = dashboard()
    assert d["uid"] == "calwatch-cell"
    assert d["id"] is None  # provisioning assigns the id; the uid is the stable key
    assert isinstance(d["schemaVersion"], int) and d["schemaVersion"] >= 39
    variables = {v["name"]: v for v in d["templating"]["list"]}
    assert variables["datasource"]["type"] == "datasource"
    assert variables["datasource"]["query"] == "prometheus"
    cam = variables["camera"]
    assert cam["type"] == "query"
    assert cam["definition"] == "label_values(calwatch_check_verdict, camera)"
    assert cam["query"]["query"] == cam["definition"]
    assert cam["datasource"] == {"type": "prometheus", "uid": "${datasource}"}
    assert "__inputs" not in d  # import-only section: provisioning would not resolve it


def test_every_panel_has_a_datasource_and_a_target() -> None:
    panels = query_panels()
    assert len(panels) >= 12
    ids = [p["id"] for p in all_panels(dashboard()["panels"])]
    assert len(ids) == len(set(ids)), "duplicate panel ids"
    for p in panels:
        assert p["datasource"] == {"type": "prometheus", "uid": "${datasource}"}, p["title"]
        assert p["targets"], f"panel {p['title']!r} has no target"
        refs = [t["refId"] for t in p["targets"]]
        assert len(refs) == len(set(refs)), p["title"]
        for t in p["targets"]:
            assert t["datasource"] == p["datasource"], p["title"]
            assert t["expr"].strip(), p["title"]
        if "$camera" not in json.dumps(p["targets"]):
            continue
        for t in p["targets"]:  # a camera selection must be a regex match (multi-value, All)
            assert 'camera=~"$camera"' in t["expr"], (p["title"], t["expr"])


def test_the_brief_panels_are_there() -> None:
    exprs = " ".join(e for _, e in expressions())
    titles = {p["title"] for p in query_panels()}
    for needed in [
        "1000 * calwatch_drift_translation_meters",
        "deg(calwatch_drift_rotation_radians",
        'calwatch_drift_threshold_meters{camera=~"CAM-0001",level="warn"}',
        'calwatch_drift_threshold_meters{camera=~"CAM-0001",level="alarm"}',
        'calwatch_drift_threshold_radians{camera=~"CAM-0001",level="alarm"}',
        "calwatch_drift_noise_floor_meters",
        "calwatch_check_verdict",
        "rate(calwatch_checks_total",
        "time() - calwatch_last_successful_check_timestamp_seconds",
        "calwatch_check_interval_seconds",
        "calwatch_calibration_info",
        "rate(calwatch_picks_logged_total",
        "rate(calwatch_pick_frames_dropped_total",
        "calwatch_pick_log_queue_depth",
        'up{job="calwatch"}',
    ]:
        assert needed in exprs, needed
    assert {"Translation drift (mm)", "Rotation drift (deg)", "Last verdict"} <= titles
    table = next(p for p in query_panels() if p["title"] == "Active calibrations")
    assert table["type"] == "table" and table["targets"][0]["format"] == "table"
    stale = next(o for o in table["fieldConfig"]["overrides"] if o["matcher"]["options"] == "stale")
    assert "STALE" in json.dumps(stale)


BUILTIN_PANELS = {"row", "stat", "timeseries", "state-timeline", "table"}


def test_layout_uses_builtin_panels_without_overlap() -> None:
    """Only core panel plugins (no plugin to install), inside the 24-column grid, no overlap."""
    cells: dict[tuple[int, int], str] = {}
    for p in all_panels(dashboard()["panels"]):
        assert p["type"] in BUILTIN_PANELS, p["title"]
        g = p["gridPos"]
        assert g["x"] >= 0 and g["w"] > 0 and g["x"] + g["w"] <= 24, p["title"]
        for x in range(g["x"], g["x"] + g["w"]):
            for y in range(g["y"], g["y"] + g["h"]):
                other = cells.setdefault((x, y), p["title"])
                assert other == p["title"], f"{p['title']!r} overlaps {other!r}"


def test_verdict_value_mappings_cover_every_verdict() -> None:
    for p in query_panels():
        if "calwatch_check_verdict" not in p["targets"][0]["expr"]:
            continue
        expr = p["targets"][0]["expr"]
        codes = dict(re.findall(r'verdict="(\w+)"\} == 1\) \* (\d)', expr))
        assert set(codes) == {v.value for v in Verdict}, p["title"]
        mapping = p["fieldConfig"]["defaults"]["mappings"][0]["options"]
        for verdict, code in codes.items():
            assert mapping[code]["text"] == verdict.upper(), (p["title"], verdict)


# --- metric names against the real exposition -------------------------------------------------


def test_metric_name_extraction_sees_through_functions_and_labels() -> None:
    expr = 'sum by (camera, le) (rate(foo_bucket{camera=~"a|b",le!="x"}[2m])) / on(camera) bar'
    assert metric_names(expr) == {"foo_bucket", "bar"}
    assert metric_names("time() - deg(baz) > bool 1e3") == {"baz"}


def test_every_metric_used_exists_in_the_exposition() -> None:
    exposed = {name for name, _, _, _ in exposition_samples()} | {"up"}
    used: set[str] = set()
    for where, expr in expressions():
        names = metric_names(expr)
        assert names, f"{where}: no metric in {expr!r}"
        missing = names - exposed
        assert not missing, f"{where}: {sorted(missing)} not exported by calwatch"
        used |= names
    # the check can fail: a counter's bare name (without _total) is not a series Prometheus has
    assert "calwatch_picks_logged" not in exposed and "calwatch_checks" not in exposed
    # and the dashboard covers the contract's headline series
    assert {"calwatch_drift_translation_meters", "calwatch_calibration_info", "up"} <= used


# --- promtool -----------------------------------------------------------------------------------


def test_every_query_is_valid_promql(promtool: str, tmp_path: Path) -> None:
    exprs = expressions()
    write_rules(tmp_path / "grafana.yml", exprs)
    res = run(promtool, tmp_path, "check", "rules", "grafana.yml")
    assert res.returncode == 0, res.stdout + res.stderr
    assert f"SUCCESS: {len(exprs)} rules found" in res.stdout


def test_promtool_rejects_a_broken_query(promtool: str, tmp_path: Path) -> None:
    """The check above can fail: one unbalanced query among the real ones is reported."""
    exprs = [*expressions(), ("broken", "sum(rate(calwatch_checks_total[2m])")]
    records = write_rules(tmp_path / "grafana.yml", exprs)
    res = run(promtool, tmp_path, "check", "rules", "grafana.yml")
    assert res.returncode != 0
    assert f'"{records[-1]}": could not parse expression' in res.stdout + res.stderr
    assert records[-2] not in res.stdout + res.stderr


def rule_test(tmp_path: Path, exprs: list[tuple[str, str]]) -> list[str]:
    """A promtool rule test: series from the real exposition (one sample a minute, gauges flat,
    counters growing by 1, with ``job``/``instance`` as a scrape adds them) and, for each query,
    that it returns data."""
    records = write_rules(tmp_path / "grafana.yml", exprs)
    target = {"job": "calwatch", "instance": "127.0.0.1:9468"}
    series = [
        {
            "series": series_name(name, {**labels, **target}),
            "values": f"{value!r}+{1 if grows else 0}x15",
        }
        for name, labels, value, grows in exposition_samples()
    ]
    series.append({"series": series_name("up", target), "values": "1+0x15"})
    tests = [
        {
            "interval": "1m",
            "input_series": series,
            "promql_expr_test": [
                {
                    "expr": f"(count({r}) > bool 0) or vector(0)",
                    "eval_time": "10m",
                    "exp_samples": [{"labels": "{}", "value": 1}],
                }
                for r in records
            ],
        }
    ]
    (tmp_path / "grafana_test.yml").write_text(
        yaml.safe_dump({"rule_files": ["grafana.yml"], "evaluation_interval": "1m", "tests": tests})
    )
    return records


def test_every_query_returns_data_on_a_live_exposition(promtool: str, tmp_path: Path) -> None:
    exprs = expressions()
    records = rule_test(tmp_path, exprs)
    res = run(promtool, tmp_path, "test", "rules", "grafana_test.yml")
    empty = [w for r, (w, _) in zip(records, exprs, strict=True) if f"count({r})" in res.stdout]
    assert res.returncode == 0, f"queries without data: {empty}\n{res.stdout}{res.stderr}"


def test_a_query_matching_nothing_is_caught(promtool: str, tmp_path: Path) -> None:
    """The data check can fail: a wrong label value (level="warning") returns nothing."""
    exprs = [*expressions(), ("wrong level", 'calwatch_drift_threshold_meters{level="warning"}')]
    records = rule_test(tmp_path, exprs)
    res = run(promtool, tmp_path, "test", "rules", "grafana_test.yml")
    assert res.returncode != 0
    assert records[-1] in res.stdout + res.stderr


# --- provisioning -------------------------------------------------------------------------------


def test_provisioning_file_is_a_dashboard_provider() -> None:
    prov = yaml.safe_load((GRAFANA / "provisioning.yml").read_text())
    assert prov["apiVersion"] == 1
    [provider] = prov["providers"]
    assert provider["type"] == "file"
    path = provider["options"]["path"]
    assert path.startswith("/")
    guide = (REPO / "docs" / "deployment.md").read_text()
    assert "deploy/grafana/calwatch-dashboard.json" in guide
    assert "deploy/grafana/provisioning.yml" in guide
    assert path in guide  # the install line copies the dashboard where the provider looks


def panel_expr(title: str, ref: str = "A") -> str:
    p = next(p for p in query_panels() if p["title"] == title)
    return concrete(next(t["expr"] for t in p["targets"] if t["refId"] == ref))


def test_panel_values_match_the_exported_state(promtool: str, tmp_path: Path) -> None:
    """Known state in, known numbers out: the restored warn verdict maps to code 1 (WARN), 0.6 mm
    and 2e-4 rad drift read as 0.6 mm and 0.011459 deg, the 1 mm alarm line as 1 mm."""
    cases = [
        ("Last verdict", "A", f'{{camera="{CAMERA}"}}', 1.0),
        ("Translation drift (mm)", "A", None, 0.6),
        (
            "Translation drift (mm)",
            "C",
            f'{{camera="{CAMERA}",instance="127.0.0.1:9468",job="calwatch",level="alarm"}}',
            1.0,
        ),
        ("Rotation drift (deg)", "A", None, 0.011459155902616465),
        ("Noise floor", "A", None, 0.2),
    ]
    exprs = [(f"{t} / {r}", panel_expr(t, r)) for t, r, _, _ in cases]
    records = rule_test(tmp_path, exprs)
    data = yaml.safe_load((tmp_path / "grafana_test.yml").read_text())
    plain = f'{{camera="{CAMERA}",instance="127.0.0.1:9468",job="calwatch"}}'
    data["tests"][0]["promql_expr_test"] = [
        {
            "expr": f"round({rec} * 1e9) / 1e9",
            "eval_time": "10m",
            "exp_samples": [{"labels": labels or plain, "value": round(value, 9)}],
        }
        for rec, (_, _, labels, value) in zip(records, cases, strict=True)
    ]
    (tmp_path / "grafana_test.yml").write_text(yaml.safe_dump(data))
    res = run(promtool, tmp_path, "test", "rules", "grafana_test.yml")
    assert res.returncode == 0, res.stdout + res.stderr
