"""Keeps the curated ``__all__`` of the fiducial/drift modules honest."""

from __future__ import annotations

import importlib
import inspect

import pytest

MODULES = [
    "registry.core.fiducial",
    "registry.core.fiducial_measurement",
    "registry.core.fiducial_check",
    "registry.core.drift",
    "monitor.check.metrics",
]


@pytest.mark.parametrize("name", MODULES)
def test_all_lists_exactly_the_public_definitions(name: str) -> None:
    mod = importlib.import_module(name)
    exported = set(mod.__all__)
    assert all(hasattr(mod, n) for n in exported), exported - set(dir(mod))
    defined = {
        n
        for n, obj in vars(mod).items()
        if not n.startswith("_")
        and (inspect.isclass(obj) or inspect.isfunction(obj))
        and getattr(obj, "__module__", None) == name
    }
    assert defined <= exported, f"public but not in __all__: {defined - exported}"
