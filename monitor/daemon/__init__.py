"""The daemon: the long-running service around the check — its state, the HTTP API and its
guard, the pick service, systemd notification, credentials, and ``calwatch doctor``.

May import :mod:`monitor.check`, never :mod:`monitor.demo` (import-linter enforces it).
"""
