"""docs/metrics.md names every Prometheus metric the code defines (the metrics contract)."""

from __future__ import annotations

import ast
import re

from tests.conftest import REPO
from tests.docs.markdown import DOCS

KINDS = {"Counter": "_total", "Gauge": "", "Histogram": "", "Summary": "", "Info": "_info"}
"""prometheus_client collector classes and the suffix the exposition adds to their name."""


def defined_metrics() -> set[str]:
    """The exposed name of every collector constructed with a literal name in the packages."""
    names = set()
    for package in ("registry", "monitor", "cli"):
        for path in (REPO / package).rglob("*.py"):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if not isinstance(node, ast.Call) or not node.args:
                    continue
                func = node.func
                kind = func.attr if isinstance(func, ast.Attribute) else getattr(func, "id", "")
                first = node.args[0]
                if kind in KINDS and isinstance(first, ast.Constant):
                    assert isinstance(first.value, str), f"{path}: {kind}({first.value!r})"
                    names.add(first.value.removesuffix("_total") + KINDS[kind])
    return names


def test_every_metric_is_documented() -> None:
    defined = defined_metrics()
    assert {"calwatch_checks_total", "calwatch_pick_index_pending"} <= defined, defined
    text = (DOCS / "metrics.md").read_text(encoding="utf-8")
    documented = set(re.findall(r"`(calwatch_\w+)[{`]", text))
    missing = sorted(defined - documented)
    assert not missing, f"docs/metrics.md lacks {missing}"
    unknown = sorted(n for n in documented if n not in defined)
    assert not unknown, f"docs/metrics.md documents metrics no code defines: {unknown}"
