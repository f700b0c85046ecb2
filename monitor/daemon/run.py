"""``calwatch daemon``: the scheduler, the metrics and the HTTP API in one service.

Start-up, in order: read ``[registry]``, ``[monitor]``, ``[daemon]`` (a bind address other than
loopback without a token is refused); open the registry (an unmigrated or newer schema, or an
unreachable database, is a one-line error and exit 1); open the cameras; load each camera's
calibration; export the configuration and restore the metrics from the ``checks`` table (so a
restart fakes no overdue alert); start the scheduler (a missed shift runs once as ``catch-up``);
serve (uvicorn bounded against slow clients by the ``[daemon]`` limits:
:mod:`monitor.daemon.http_server`); tell systemd ``READY=1`` and ping the watchdog while the
scheduler runs.

SIGTERM/SIGINT: stop serving, stop the scheduler (the running check finishes), ``STOPPING=1``,
close the cameras and the registry, exit 0. Logs go to stderr (journald).

The pick log (``[picklog]``, when enabled): one ``PickLogger`` over the configured cameras'
active calibration sets, on the same ``CollectorRegistry``; it takes ``POST /v1/picks`` and every
check's frames, follows calibration changes, and on SIGTERM drains its queue and finishes the
MCAP file (after the scheduler stopped) before exit 0; every written pick goes into the registry's
pick index (``PickIndex``, ``calwatch review list``). A leftover file of an unclean stop is
repaired at start-up; an unwritable directory is a one-line error and exit 1.
"""

from __future__ import annotations

import ipaddress
import logging
import os
import platform
import signal
import threading
import time
from contextlib import ExitStack
from types import FrameType

import uvicorn
from prometheus_client import CollectorRegistry

from monitor.check.capture import open_configured_camera
from monitor.check.checks import CheckRunner
from monitor.check.commission import predicted_floor
from monitor.check.metrics import SUCCESSFUL, MonitorMetrics, RestoredCheck
from monitor.check.scheduler import MonitorScheduler
from monitor.check.shifts import longest_gap_s
from monitor.check.store import DB_ERRORS, last_check, last_success_ns
from monitor.config import DaemonSettings, MonitorSettings, PickLogSettings, load_section
from monitor.daemon.api import make_app
from monitor.daemon.credentials import daemon_token
from monitor.daemon.http_server import HttpLimits, make_server
from monitor.daemon.pick_service import PickLogService, pick_directory
from monitor.daemon.state import DaemonState
from monitor.daemon.systemd import Notifier, watchdog_interval_s
from monitor.opencv_build import video_support
from monitor.picklog.index import PickIndex
from registry.core.drift import threshold_warnings
from registry.db.engine import redact_url
from registry.errors import CalwatchError, DatabaseUnavailable, InvalidInput
from registry.provenance import opencv_version, software_version
from registry.settings import load_registry_settings, resolve_db
from registry.store import Registry

__all__ = ["CannotServe", "DatabaseUnreachable", "InsecureBind", "run_daemon"]

log = logging.getLogger(__name__)

DEFAULT_INTERVAL_S = 86400.0


class InsecureBind(InvalidInput):
    """The API would listen beyond loopback without a bearer token."""

    def __init__(self, host: str) -> None:
        self.host = host
        super().__init__(
            f"[daemon] host {host!r} is not loopback: set [daemon] token_credential (a "
            "systemd credential) or token (or CALWATCH_DAEMON_TOKEN) to serve beyond "
            "127.0.0.1, or bind 127.0.0.1"
        )


class CannotServe(CalwatchError, ConnectionError):
    """The HTTP server could not listen (address in use, not an address of this host)."""

    def __init__(self, host: str, port: int) -> None:
        self.host = host
        self.port = port
        super().__init__(
            f"cannot listen on {host}:{port} (address in use or not on this host): change "
            "[daemon] host/port or stop what holds it"
        )


class DatabaseUnreachable(CalwatchError, ConnectionError):
    """The registry database cannot be reached at start-up."""

    def __init__(self, url: str, problem: str) -> None:
        self.url = url
        super().__init__(f"registry database unreachable at start-up ({url}): {problem}")


def _is_loopback(host: str) -> bool:
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host).is_loopback
    except ValueError:
        return False


def _problem(exc: Exception) -> str:
    if isinstance(exc, DatabaseUnavailable):
        return exc.problem
    return str(exc).splitlines()[0][:200]


def _restore(runner: CheckRunner, metrics: MonitorMetrics, interval_s: float) -> None:
    cfg, snap = runner.cfg, runner.snapshot
    floor = None
    below = 0
    if snap is not None and snap.reference is not None:
        floor = predicted_floor(cfg, snap.reference)
        warnings = threshold_warnings(cfg.thresholds(), floor)
        below = len(warnings)
        for w in warnings:
            log.warning("camera %s: %s", cfg.serial, w.message)
    metrics.configure_camera(
        cfg.serial,
        interval_s=interval_s,
        thresholds=cfg.thresholds(),
        floor=floor,
        thresholds_below_floor=below,
    )
    engine = runner.registry.engine
    last = last_check(engine, cfg.serial)
    success = last_success_ns(engine, cfg.serial)
    if success is None and snap is not None and snap.reference is not None:
        success = snap.loaded_ns if last is None else None
    restored = None
    if last is not None:
        restored = RestoredCheck(
            last.verdict,
            last.finished_ns,
            last.reason,
            last.translation_drift_m if last.verdict in SUCCESSFUL else None,
            last.rotation_drift_rad if last.verdict in SUCCESSFUL else None,
        )
    metrics.restore(cfg.serial, restored, success)


def run_daemon(
    db_url: str | None,
    config_path: str | None,
    *,
    check_every_s: float | None = None,
    port: int | None = None,
    environ: dict[str, str] | None = None,
) -> int:
    """Run until SIGTERM/SIGINT; returns the exit code (0 after a clean shutdown)."""
    env = dict(os.environ if environ is None else environ)
    logging.getLogger().setLevel(min(logging.getLogger().level, logging.INFO))
    logging.getLogger("apscheduler").setLevel(logging.WARNING)  # one line per check is ours
    reg_settings = load_registry_settings(config_path)
    monitor = load_section(MonitorSettings, config_path)
    daemon = load_section(DaemonSettings, config_path)
    picklog = load_section(PickLogSettings, config_path)
    token = daemon_token(daemon, env)
    if not _is_loopback(daemon.host) and not token:
        raise InsecureBind(daemon.host)
    every = check_every_s or daemon.check_every_s
    log.info("%s", video_support().summary())
    target = resolve_db(db_url, reg_settings)
    try:
        registry = Registry.open(target.url, gates=reg_settings.gates())
    except DB_ERRORS as exc:
        raise DatabaseUnreachable(redact_url(target.url), _problem(exc)) from exc
    notifier = Notifier(env)
    with ExitStack() as stack:
        stack.callback(registry.close)
        metrics_registry = CollectorRegistry()
        metrics = MonitorMetrics(
            metrics_registry,
            version=software_version(),
            opencv=opencv_version(),
            python=platform.python_version(),
        )
        runners = []
        for cfg in monitor.cameras:
            cam = stack.enter_context(open_configured_camera(cfg))
            runners.append(CheckRunner(cfg, cam, registry, time.time_ns, metrics))
        scheduler = MonitorScheduler(monitor, runners, check_every_s=every)
        gap = longest_gap_s(list(scheduler.triggers.values()), time.time_ns())
        interval_s = every if every is not None else (gap or DEFAULT_INTERVAL_S)
        state = DaemonState(
            registry,
            runners,
            scheduler,
            metrics,
            metrics_registry,
            token,
            daemon.max_request_bytes,
            software_version(),
        )
        if picklog.enabled:
            index = PickIndex(registry.engine, registry=metrics_registry)
            stack.callback(index.close)  # after the logger drained into it (LIFO)
            pick_log = PickLogService(
                picklog,
                pick_directory(picklog, reg_settings, env),
                monitor.cameras,
                registry,
                metrics_registry,
                index_sink=index,
                tf_frames=reg_settings.tf_names().robot_frames(),
                tf_cam_frames=reg_settings.tf_cam_frames,
                removal_sink=index.files_removed,
                load_snapshots=lambda: [r.load() for r in runners],
            )
            stack.callback(pick_log.close)  # after the scheduler stopped (LIFO), before cameras
            state.pick_log = pick_log
            for r in runners:
                r.frame_sink = pick_log.log_check
        try:
            state.refresh_calibrations(starting=True)  # an unwritable pick log: exit 1
            for r in runners:
                _restore(r, metrics, interval_s)
        except DB_ERRORS as exc:
            raise DatabaseUnreachable(redact_url(target.url), _problem(exc)) from exc
        return _serve(state, daemon, port, notifier, env)
    return 0  # pragma: no cover  (ExitStack does not swallow)


def _serve(
    state: DaemonState,
    daemon: DaemonSettings,
    port: int | None,
    notifier: Notifier,
    env: dict[str, str],
) -> int:
    stop = threading.Event()
    limits = HttpLimits(
        header_timeout_s=daemon.header_timeout_s,
        body_timeout_s=daemon.body_timeout_s,
        keep_alive_timeout_s=daemon.keep_alive_timeout_s,
        max_connections=daemon.max_connections,
        max_header_bytes=daemon.max_header_bytes,
    )
    server = make_server(
        make_app(state),
        daemon.host,
        daemon.port if port is None else port,
        limits,
        state.metrics_registry,
    )
    config = server.config

    def on_signal(sig: int, frame: FrameType | None) -> None:
        # uvicorn stops serving on the signal and re-raises it afterwards; this handler takes
        # that re-raise so the shutdown below runs and the exit code is 0.
        stop.set()
        server.should_exit = True

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGTERM, signal.SIGINT)}
    state.scheduler.start()
    pinger = threading.Thread(
        target=_watch, args=(state, server, notifier, env, stop), name="sd-notify", daemon=True
    )
    pinger.start()
    try:
        server.run()
    except SystemExit:  # uvicorn exits (code 3) when it cannot bind; reported below
        log.debug("uvicorn exited during start-up", exc_info=True)
    finally:
        stop.set()
        notifier.stopping()
        log.info("stopping: scheduler, cameras, registry")
        state.scheduler.shutdown(wait=True)
        for s, h in previous.items():
            signal.signal(s, h)
    if not server.started:
        raise CannotServe(config.host, config.port)
    log.info("calwatch daemon stopped")
    return 0


def _status(state: DaemonState) -> str:
    parts = []
    for r in state.runners:
        snap = r.snapshot
        parts.append(
            f"{r.cfg.serial}: {'commissioned' if snap and snap.reference else 'uncommissioned'}"
        )
    db = "db ok" if state.db_error is None else "DB UNREACHABLE"
    return f"{len(state.runners)} camera(s), {db}; " + ", ".join(parts)


def _watch(
    state: DaemonState,
    server: uvicorn.Server,
    notifier: Notifier,
    env: dict[str, str],
    stop: threading.Event,
) -> None:
    while not server.started and not stop.is_set():
        stop.wait(0.05)
    if stop.is_set():
        return
    cfg = server.config
    log.info("calwatch daemon serving on http://%s:%d", cfg.host, cfg.port)
    notifier.ready(_status(state))
    interval = watchdog_interval_s(env) or 10.0
    while not stop.wait(interval):
        if state.probe_db():
            state.refresh_calibrations()  # calibration_info follows registrations while running
        if state.scheduler.running:
            notifier.watchdog()
        notifier.status(_status(state))
