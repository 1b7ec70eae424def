"""The command line run in the test's own process (much faster than a subprocess for the fuzz tests):
exit status and stderr, a hang turned into a test failure by an alarm."""

from __future__ import annotations

import contextlib
import io
import os
import signal
import sys
from pathlib import Path

import pytest


class _Hang(Exception):
    pass


def _alarm(signum, frame):
    raise _Hang()


def run_cmpio(argv: list[str], seconds: int, cwd: Path | None = None) -> tuple[int, str]:
    """`cmpio ARGV...` in-process (from `cwd` if given): (exit status, stderr); pytest.fail if it runs
    longer than `seconds`. The folder locks it took are released afterwards, as a process exit would."""
    from cmpio import cli

    err = io.StringIO()
    old_argv, old_cwd = sys.argv, os.getcwd()
    old = signal.signal(signal.SIGALRM, _alarm)
    signal.alarm(seconds)
    try:
        if cwd is not None:
            os.chdir(cwd)
        sys.argv = ["cmpio", *argv]
        with (
            contextlib.redirect_stderr(err),
            contextlib.redirect_stdout(io.StringIO()),
            pytest.raises(SystemExit) as done,
        ):
            cli.main()
            sys.exit(0)
    except _Hang:
        pytest.fail(f"cmpio {' '.join(argv)} hung")
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
        sys.argv = old_argv
        os.chdir(old_cwd)
        for fd in cli._LOCKED.values():
            os.close(fd)
        cli._LOCKED.clear()
    return done.value.code or 0, err.getvalue()
