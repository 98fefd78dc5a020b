"""The ``vesselfmu`` command as users run it: the installed executable in a subprocess
(:func:`vesselfmu`), or the same entry (:func:`vesselfmu.cli.main`) in this process
(:func:`cli`), which saves starting Python and importing torch for each of many bad inputs."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

from vesselfmu.cli import main

VESSELFMU = Path(sys.executable).parent / "vesselfmu"


def vesselfmu(*arguments, cwd, timeout: float = 600, **options) -> subprocess.CompletedProcess:
    """Run the installed ``vesselfmu ARGUMENTS`` in ``cwd``; text output captured."""
    return subprocess.run([str(VESSELFMU), *map(str, arguments)], cwd=cwd, capture_output=True,
                          text=True, timeout=timeout, **options)


def cli(*arguments, cwd) -> subprocess.CompletedProcess:
    """``vesselfmu ARGUMENTS`` through :func:`vesselfmu.cli.main` in ``cwd``, in this process;
    argparse's usage errors (SystemExit) become their exit code, as in the executable."""
    out, err = io.StringIO(), io.StringIO()
    previous = os.getcwd()
    os.chdir(cwd)
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            try:
                code = main([str(a) for a in arguments])
            except SystemExit as exit_:
                code = exit_.code if isinstance(exit_.code, int) else 2
    finally:
        os.chdir(previous)
    return subprocess.CompletedProcess(list(arguments), code, out.getvalue(), err.getvalue())
