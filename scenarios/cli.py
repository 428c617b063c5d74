"""What every command line of the project shares: exit codes, flag overrides, progress lines.

Exit codes (one meaning each)::

    0  ok
    1  a bug: an uncaught exception (Python prints the traceback)
    2  bad input: a flag, a file or the output location (one line on stderr, nothing run
       or nothing of the old result lost)
    3  some runs failed (a sweep or an evaluation finished the others and says which failed)
"""
from __future__ import annotations

import argparse
import re
import signal
import sys
import threading
import time
from typing import Any, Callable, TextIO

from ecp.errors import InputError
from scenarios.outputs import is_output_oserror

__all__ = ["EXIT_BAD_INPUT", "EXIT_BUG", "EXIT_OK", "EXIT_RUNS_FAILED", "CLI_OVERRIDE_KEYS",
           "HelpFormatter", "Progress", "apply_cli_overrides", "run_cli"]

EXIT_OK = 0
EXIT_BUG = 1
EXIT_BAD_INPUT = 2
EXIT_RUNS_FAILED = 3

#: flag -> key of :meth:`scenarios.config.Scenario.replace` for the flags that override the file
CLI_OVERRIDE_KEYS = {"--seed": "seed", "--traffic": "traffic", "--prediction-mode": "prediction_mode",
                     "--buses": "fleet.buses", "--spares": "fleet.spares",
                     "--service-end": "service_end", "--probe-speeds": "probe_speeds"}
# "<source>: [table] key: problem" or "<source>: key: problem" -> "problem"
_FILE_BLAME = re.compile(r"^(?:[^:\[]*: )?(?:\[[^\]]*\] )?[\w.]+: (?P<problem>.*)$")


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """``--help`` shows every option's default, except where it is None (the help says what
    happens then) or a flag's False."""

    def _get_help_string(self, action):
        if action.default is None or action.default is False:
            return action.help
        return super()._get_help_string(action)


def _terminated(signum, _frame):
    raise SystemExit(128 + signum)


def run_cli(body: Callable[[], int]) -> int:
    """``body()``'s exit code; an InputError becomes ``error: <one line>`` on stderr and exit 2.

    So does an OSError meaning the output location cannot take a file (full disk, read-only,
    file size limit: :func:`scenarios.outputs.is_output_oserror`). Every other exception
    propagates (a bug: traceback, exit 1).

    A SIGTERM (``kill PID``, a batch system's time limit) becomes ``SystemExit(143)`` while
    ``body`` runs, so its ``finally`` blocks and context managers run as for Ctrl-C: a killed
    run removes its staging directory (:func:`scenarios.outputs.staged_output`) and closes
    SUMO instead of leaving both behind.
    """
    if threading.current_thread() is not threading.main_thread():
        return _run_body(body)
    previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        return _run_body(body)
    finally:
        signal.signal(signal.SIGTERM, previous if previous is not None else signal.SIG_DFL)


def _run_body(body: Callable[[], int]) -> int:
    try:
        return body()
    except InputError as exc:
        print(f"error: {str(exc).splitlines()[0] if str(exc) else type(exc).__name__}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except OSError as exc:
        if not is_output_oserror(exc):
            raise
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"error: {where}cannot write ({exc.strerror or str(exc).splitlines()[0]})", file=sys.stderr)
        return EXIT_BAD_INPUT


def apply_cli_overrides(scenario, overrides: dict[str, Any], keys: dict[str, str] | None = None):
    """``scenario`` with each flag's value applied; a bad value's message names the flag.

    ``overrides`` maps a flag (``"--seed"``) to its value (None: flag not given, skipped);
    ``keys`` maps flags to :meth:`Scenario.replace` keys (default :data:`CLI_OVERRIDE_KEYS`).
    ``apply_cli_overrides(sc, {"--seed": -1})`` raises ``InputError("--seed: expected an
    integer >= 0, got -1")``, not the file's ``default.toml: [meta] seed: ...``. Flags are
    applied one at a time, in order, so the message names the flag that broke it.
    """
    keys = CLI_OVERRIDE_KEYS if keys is None else keys
    for flag, value in overrides.items():
        if value is None:
            continue
        if flag not in keys:
            raise InputError(f"{flag}: not a scenario override (known: {', '.join(keys)})")
        try:
            scenario = scenario.replace(**{keys[flag]: value})
        except InputError as exc:
            m = _FILE_BLAME.match(str(exc))
            raise InputError(f"{flag}: {m['problem'] if m else str(exc)}") from None
    return scenario


class Progress:
    """Progress of N units of work: a tqdm bar on a terminal, else one line every ``every_s``.

    Without a terminal (CI logs, ``nohup``, a pipe) a line like
    ``sweep example: 3/8 runs done, 1 failed, 2m10s elapsed, ~3m20s left`` is printed to
    ``stream`` at most every ``every_s`` seconds, and once at the end.
    """

    def __init__(self, total: int, desc: str, unit: str = "run", every_s: float = 30.0,
                 stream: TextIO | None = None, tty: bool | None = None):
        self.total, self.desc, self.unit, self.every_s = total, desc, unit, every_s
        self.stream = stream or sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.done, self.failed = 0, 0
        self.t0 = self._last = time.monotonic()
        self._bar, self._closed = None, False
        if self.tty:
            from tqdm import tqdm
            self._bar = tqdm(total=total, desc=desc, unit=unit, file=self.stream)

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def update(self, n: int = 1, failed: int = 0) -> None:
        self.done += n
        self.failed += failed
        if self._bar is not None:
            self._bar.update(n)
            self._bar.set_postfix(failed=self.failed)
        elif time.monotonic() - self._last >= self.every_s:
            self._line()

    def write(self, message: str) -> None:
        """A one-line message that does not garble the bar."""
        if self._bar is not None:
            self._bar.write(message, file=self.stream)
        else:
            print(message, file=self.stream, flush=True)

    def line(self) -> str:
        el = time.monotonic() - self.t0
        text = (f"{self.desc}: {self.done}/{self.total} {self.unit}s done, {self.failed} failed, "
                f"{_dur(el)} elapsed")
        if 0 < self.done < self.total:
            text += f", ~{_dur(el / self.done * (self.total - self.done))} left"
        return text

    def _line(self) -> None:
        self._last = time.monotonic()
        print(self.line(), file=self.stream, flush=True)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self._bar is not None:
            self._bar.close()
            self._bar = None
        elif self.total:
            self._line()


def _dur(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600}h{s // 60 % 60:02d}m" if s >= 3600 else f"{s // 60}m{s % 60:02d}s"
