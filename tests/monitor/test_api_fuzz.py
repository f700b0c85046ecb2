"""Schema-driven fuzzing of the HTTP API (hypothesis over the app's own OpenAPI routes):
no input gives a server error, and the guard answers 401/413 before any route runs."""

from __future__ import annotations

import asyncio
import json
import math
from collections.abc import Iterator
from typing import Any

import httpx
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from prometheus_client import CollectorRegistry

from monitor.check.checks import CheckRunner
from monitor.check.metrics import MonitorMetrics
from monitor.check.scheduler import MonitorScheduler
from monitor.config import MonitorSettings
from monitor.daemon.api import make_app
from monitor.daemon.state import DaemonState
from monitor.sim.cell import Fault, FaultKind
from tests.monitor.cellkit import Kit, make_kit

TOKEN = "fuzz-token"


class ApiClient:
    """A synchronous client over the ASGI app in-process (httpx's ASGITransport)."""

    def __init__(self, app: Any) -> None:
        self.transport = httpx.ASGITransport(app=app, raise_app_exceptions=False)

    def request(self, method: str, path: str, **kw: Any) -> httpx.Response:
        async def go() -> httpx.Response:
            async with httpx.AsyncClient(transport=self.transport, base_url="http://t") as c:
                return await c.request(method, path, **kw)

        return asyncio.run(go())

    def get(self, path: str, **kw: Any) -> httpx.Response:
        return self.request("GET", path, **kw)

    def post(self, path: str, **kw: Any) -> httpx.Response:
        return self.request("POST", path, **kw)


AUTH = {"Authorization": f"Bearer {TOKEN}"}


@pytest.fixture(scope="module")
def client(tmp_path_factory: pytest.TempPathFactory) -> Iterator[tuple[ApiClient, Kit]]:
    kit = make_kit(tmp_path_factory.mktemp("fuzz"), frames=4)
    assert kit.camera.cell is not None
    # Disconnected camera: every accepted check is an instant, stored "failed" verdict.
    kit.camera.cell.faults.append(Fault(FaultKind.DISCONNECT, 0))
    reg = CollectorRegistry()
    metrics = MonitorMetrics(reg, version="t", opencv="5", python="3")
    runner = CheckRunner(kit.cfg, kit.camera, kit.registry, kit.clock, metrics)
    sched = MonitorScheduler(MonitorSettings(cameras=(kit.cfg,)), [runner], clock=kit.clock)
    state = DaemonState(kit.registry, [runner], sched, metrics, reg, TOKEN, 4096, "t", kit.clock)
    state.refresh_calibrations()
    yield ApiClient(make_app(state)), kit
    kit.registry.close()


json_values = st.recursive(
    st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False) | st.text(max_size=20),
    lambda inner: (
        st.lists(inner, max_size=5) | st.dictionaries(st.text(max_size=10), inner, max_size=5)
    ),
    max_leaves=20,
)


def check_bodies() -> st.SearchStrategy[Any]:
    camera = st.sampled_from(["SIM-DEMO", "", "x" * 200]) | st.text(max_size=30)
    frames = st.none() | st.integers(-10, 1000) | st.floats() | st.text(max_size=5)
    pose = st.none() | st.lists(st.floats(), min_size=0, max_size=20)
    structured = st.fixed_dictionaries(
        {"camera": camera}, optional={"frames": frames, "T_base_flange": pose}
    )
    return structured | json_values


def fault_bodies() -> st.SearchStrategy[Any]:
    kinds = st.sampled_from([k.value for k in FaultKind]) | st.text(max_size=10)
    vec = st.lists(st.floats(allow_nan=False, allow_infinity=False), min_size=0, max_size=4)
    structured = st.fixed_dictionaries(
        {"camera": st.sampled_from(["SIM-DEMO", "nope"]), "kind": kinds},
        optional={"translation_mm": vec, "rotation_deg": vec, "duration_s": st.floats()},
    )
    return structured | json_values


def encode(body: Any) -> bytes:
    return json.dumps(body, allow_nan=True).encode()


def test_openapi_lists_the_routes(client: tuple[ApiClient, Kit]) -> None:
    c, _ = client
    spec = c.get("/openapi.json", headers=AUTH).json()
    assert set(spec["paths"]) >= {"/healthz", "/metrics", "/v1/checks", "/v1/calibrations/active"}


@settings(
    max_examples=150, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(body=check_bodies())
def test_post_checks_never_500(client: tuple[ApiClient, Kit], body: Any) -> None:
    c, _ = client
    r = c.post(
        "/v1/checks", content=encode(body), headers={**AUTH, "content-type": "application/json"}
    )
    assert r.status_code in (200, 404, 413, 422), (body, r.status_code, r.text)
    if r.status_code == 200:
        assert r.json()["verdict"] == "failed"


@settings(
    max_examples=100, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(body=fault_bodies())
def test_post_faults_never_500(client: tuple[ApiClient, Kit], body: Any) -> None:
    c, kit = client
    n = len(kit.camera.cell.faults) if kit.camera.cell else 0
    r = c.post(
        "/v1/sim/faults", content=encode(body), headers={**AUTH, "content-type": "application/json"}
    )
    assert r.status_code in (200, 404, 413, 422), (body, r.status_code, r.text)
    assert kit.camera.cell is not None
    assert len(kit.camera.cell.faults) == n + (r.status_code == 200)
    if r.status_code == 200 and isinstance(body, dict):
        assert all(math.isfinite(x) for x in body.get("translation_mm", []))


@settings(
    max_examples=60, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture]
)
@given(
    path=st.sampled_from(["/healthz", "/metrics", "/v1/checks", "/v1/calibrations/active", "/x"]),
    auth=st.none() | st.text(max_size=40),
)
def test_guard_refuses_without_the_token(
    client: tuple[ApiClient, Kit], path: str, auth: str | None
) -> None:
    c, _ = client
    headers = {} if auth is None else {"Authorization": auth}
    try:
        r = c.get(path, headers=headers)
    except UnicodeEncodeError:  # not a header value a client can send
        return
    scheme, _, given = (auth or "").partition(" ")
    if scheme.lower() == "bearer" and given.lstrip(" ") == TOKEN:  # RFC 7235: scheme in any case
        assert r.status_code != 401
    else:
        assert r.status_code == 401 and r.headers["www-authenticate"] == "Bearer"


def test_guard_limits_size(client: tuple[ApiClient, Kit]) -> None:
    c, _ = client
    r = c.post(
        "/v1/checks", content=b"x" * 5000, headers={**AUTH, "content-type": "application/json"}
    )
    assert r.status_code == 413
