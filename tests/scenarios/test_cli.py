"""scenarios.cli: flag-named overrides, exit codes of run_cli, progress lines without a terminal."""
from __future__ import annotations

import errno
import io
from pathlib import Path

import pytest

from ecp.errors import InputError
from scenarios.cli import EXIT_BAD_INPUT, EXIT_OK, Progress, apply_cli_overrides, run_cli
from scenarios.config import default_scenario


def test_progress_without_terminal_prints_periodic_lines():
    out = io.StringIO()
    with Progress(3, "sweep tiny", "run", every_s=0.0, stream=out, tty=False) as bar:
        bar.update()
        bar.update(failed=1)
        bar.write("run x failed: boom")
        bar.update()
    lines = out.getvalue().splitlines()
    assert lines[0].startswith("sweep tiny: 1/3 runs done, 0 failed, 0m00s elapsed, ~")
    assert lines[1].startswith("sweep tiny: 2/3 runs done, 1 failed")
    assert lines[2] == "run x failed: boom"
    assert lines[3].startswith("sweep tiny: 3/3 runs done, 1 failed") and "left" not in lines[3]
    assert len(lines) == 5 and lines[4].startswith("sweep tiny: 3/3")  # the closing line, once


def test_progress_rate_limited():
    out = io.StringIO()
    bar = Progress(100, "evaluate", "run", every_s=3600.0, stream=out, tty=False)
    for _ in range(100):
        bar.update()
    bar.close()
    bar.close()
    assert out.getvalue().splitlines() == [out.getvalue().splitlines()[0]]  # only the final line
    assert out.getvalue().startswith("evaluate: 100/100 runs done")


def test_run_cli_exit_codes(capsys):
    assert run_cli(lambda: EXIT_OK) == 0

    def bad():
        raise InputError("--seed: expected an integer >= 0, got -1")

    assert run_cli(bad) == EXIT_BAD_INPUT
    assert capsys.readouterr().err == "error: --seed: expected an integer >= 0, got -1\n"

    def full():
        raise OSError(errno.ENOSPC, "No space left on device", "/data/out/trips.parquet")

    assert run_cli(full) == EXIT_BAD_INPUT
    assert capsys.readouterr().err == "error: /data/out/trips.parquet: cannot write (No space left on device)\n"

    def bug():
        raise KeyError("a bug")

    with pytest.raises(KeyError):  # a bug keeps its traceback (exit 1)
        run_cli(bug)


def test_overrides_unknown_flag():
    with pytest.raises(InputError, match=r"^--colour: not a scenario override"):
        apply_cli_overrides(default_scenario(), {"--colour": "red"})


_KILLED_RUN = """
import sys, time
from pathlib import Path
from scenarios.cli import run_cli
from scenarios.outputs import staged_output

def body():
    with staged_output(Path(sys.argv[1])) as stage:
        (stage / "trace_static.parquet").write_bytes(b"half a day")
        print("staged", flush=True)
        time.sleep(60)
    return 0

raise SystemExit(run_cli(body))
"""


def test_a_killed_run_leaves_no_staging_directory(tmp_path):
    """``kill PID`` of a whole-day run (20+ min) left ``.out.staging-*`` with its partial files
    beside the result, which staged_output promises never to leave: SIGTERM now unwinds like
    Ctrl-C, the staging directory is removed and the exit status is 143."""
    import os
    import signal
    import subprocess
    import sys

    out = tmp_path / "run"
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(p for p in (str(Path(__file__).resolve().parents[2]),
                                                                   os.environ.get("PYTHONPATH")) if p))
    proc = subprocess.Popen([sys.executable, "-c", _KILLED_RUN, str(out)], stdout=subprocess.PIPE, text=True,
                            env=env)
    try:
        assert proc.stdout.readline().strip() == "staged"
        assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".run.staging-")]
        proc.send_signal(signal.SIGTERM)
        assert proc.wait(timeout=30) == 128 + signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
    assert list(tmp_path.iterdir()) == []  # neither a result nor a half-written one beside it
