"""The CLI run inside the test process, for the runs that must succeed: the compiled kernel
and the imports are already loaded here, where each fresh interpreter would load them again
(seconds apiece). Bad input stays in a subprocess in the tests: the one-line, exit-2
contract is about the process."""

import subprocess


def twip_here(*args: str) -> subprocess.CompletedProcess:
    """``twip ARGS`` in this process: its exit code, stdout and stderr as a
    CompletedProcess (an exception the CLI did not turn into an exit code is raised)."""
    from typer.testing import CliRunner

    from twipkit.cli import app

    result = CliRunner().invoke(app, list(args))
    if result.exception is not None and not isinstance(result.exception, SystemExit):
        raise result.exception
    return subprocess.CompletedProcess(list(args), result.exit_code, result.stdout,
                                       result.stderr)
