"""The demo: ``calwatch demo``, the whole calwatch story on the virtual cell.

May import :mod:`monitor.check` and :mod:`monitor.daemon`; nothing imports it but the CLI.
"""
