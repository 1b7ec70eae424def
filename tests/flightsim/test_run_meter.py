"""Monte Carlo progress where stderr is not a terminal: lines with the counts, the failures, the time left."""

from __future__ import annotations

import io

import flightsim.run_meter as run_meter
from flightsim.run_meter import RunMeter


def test_lines_count_the_runs_and_the_failures_and_end_with_the_last_run(monkeypatch):
    monkeypatch.setattr(run_meter, "LINE_EVERY_S", 0.0)
    out = io.StringIO()
    meter = RunMeter(5, 2, True, stream=out)  # two runs from the journal of an earlier command
    for passed in (True, False, True):
        meter.tick(passed)
    meter.close()
    lines = out.getvalue().splitlines()
    assert lines[0] == "Monte Carlo: 2 of 5 runs taken from the journal of an earlier command"
    assert lines[1].startswith("Monte Carlo: 3/5 runs (0 failed), ") and "min left" in lines[1]
    assert lines[-1].startswith("Monte Carlo: 5/5 runs (1 failed), ") and "left" not in lines[-1]


def test_a_quiet_meter_says_nothing(monkeypatch):
    monkeypatch.setattr(run_meter, "LINE_EVERY_S", 0.0)
    out = io.StringIO()
    meter = RunMeter(3, 1, False, stream=out)
    meter.say("x")
    meter.tick(True)
    assert out.getvalue() == ""
