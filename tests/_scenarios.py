"""Scenario texts for tests that run SUMO days but do not test the planning history.

The built-in scenario plans on its planning history (``energy_source = "history"``), which
simulates ``history_days`` extra SUMO days on a scenario's first run; a test about something
else plans on the ECP instead so that it runs one day, not four.
"""

HISTORY_LINE = 'energy_source = "history"'


def ecp_planned(text: str) -> str:
    """The scenario file ``text`` with its plan made on the ECP's energies instead of a history."""
    if HISTORY_LINE not in text:
        raise ValueError(f"no line {HISTORY_LINE!r} in the scenario text")
    return text.replace(HISTORY_LINE, 'energy_source = "ecp"', 1)


def history_in_a_process(scenario, until: str, cache_dir: str) -> tuple[str, float]:
    """In a spawned process: the scenario's planning history from ``cache_dir`` (its directory,
    seconds simulated now); for the test of two processes asking for one history at once."""
    from scenarios.app import history_day
    from scenarios.planning_history import cached_history

    _, where, spent = cached_history(scenario, until, history_day, cache_dir, progress=lambda _: None, workers=2)
    return str(where), spent
