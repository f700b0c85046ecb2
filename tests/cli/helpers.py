"""Run the real ``calwatch`` entry point (with its one error mapping) under click's CliRunner."""

from __future__ import annotations

import sys
from dataclasses import dataclass
from unittest import mock

from click.testing import CliRunner

from cli.errors import run_mapped
from cli.main import cli


@dataclass
class Result:
    code: int
    out: str
    err: str


def calwatch(*args: str, env: dict[str, str | None] | None = None) -> Result:
    runner = CliRunner()
    with (
        runner.isolation(env=env) as (out, err, _),
        mock.patch.object(sys, "argv", ["calwatch", *args]),
    ):
        code = run_mapped(cli)
    return Result(code, out.getvalue().decode(), err.getvalue().decode())
