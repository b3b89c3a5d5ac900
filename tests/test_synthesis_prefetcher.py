"""The worker thread that runs a call ahead of its result (``synthesis.prefetcher``)."""

from __future__ import annotations

import threading
import time

import pytest

from hdt_pipeline.synthesis import prefetcher
from hdt_pipeline.synthesis.prefetcher import Prefetcher


def where(*args):
    """The arguments and the name of the thread the call ran on."""
    return args, threading.current_thread().name


@pytest.mark.parametrize("spare", [False, True])
def test_a_call_runs_on_the_worker_only_when_there_are_cores(monkeypatch, spare):
    monkeypatch.setattr(prefetcher, "cores_to_spare", lambda: spare)
    with Prefetcher() as ahead:
        ahead.start(where, 1, "a")
        args, name = ahead.result()
        assert ahead.result() == (args, name)  # taken again: the same value, not a new call
    assert args == (1, "a")
    assert name.startswith("hdt-prefetch") == spare
    assert (name == threading.current_thread().name) != spare


def test_without_a_worker_the_call_waits_for_its_result_and_reports_progress(monkeypatch):
    monkeypatch.setattr(prefetcher, "cores_to_spare", lambda: False)
    calls, seen = [], []

    def fn(x, report):
        calls.append(x)
        report(1, 1, "done")
        return 2 * x

    with Prefetcher() as ahead:
        ahead.start_reporting(fn, 4, progress=lambda *a: seen.append(a))
        assert calls == []  # nothing runs before the result is asked for
        assert ahead.result() == 8
    assert calls == [4] and seen == [(1, 1, "done")]


def test_a_cancelled_call_stops_at_its_next_report(monkeypatch):
    monkeypatch.setattr(prefetcher, "cores_to_spare", lambda: True)
    reached = []

    def rows(n, report):
        for i in range(n):
            time.sleep(0.001)
            reached.append(i)
            report(i + 1, n, "rows")
        return "ran to the end"

    with Prefetcher() as ahead:
        ahead.start_reporting(rows, 20_000)
        while not reached:
            time.sleep(0.001)
        ahead.cancel()
        stopped = len(reached)
        assert stopped < 20_000
        time.sleep(0.01)
        assert len(reached) == stopped  # it no longer runs
        # the worker runs the next call; one begun before a result is taken is dropped
        ahead.start_reporting(rows, 3)
        ahead.start_reporting(rows, 2)
        assert ahead.result() == "ran to the end"
    with pytest.raises(RuntimeError, match="no call"):
        Prefetcher().result()


def test_an_error_of_the_call_reaches_the_caller(monkeypatch):
    monkeypatch.setattr(prefetcher, "cores_to_spare", lambda: True)

    def fails():
        raise ValueError("from the worker")

    with Prefetcher() as ahead:
        ahead.start(fails)
        with pytest.raises(ValueError, match="from the worker"):
            ahead.result()
