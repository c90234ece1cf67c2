"""``services.launcher.graph.Graph``: a real ``wingman up`` started, watched and stopped."""

from __future__ import annotations

import signal
import textwrap
import threading
from collections.abc import Iterator
from pathlib import Path

import pytest

from services.launcher.graph import Graph, GraphError
from services.launcher.state import RunDir, ServiceState
from tests.launcher.helpers import read_pid, svc
from tests.support.procs import env_for_child


def graph_of(work: Path, services: str) -> Graph:
    """A Graph of ``work/graph.yaml`` (project ``watched``), its state under ``work/state``."""
    (work / "graph.yaml").write_text(
        "name: watched\nservices:\n" + textwrap.indent(textwrap.dedent(services).strip(), "  ")
    )
    return Graph(
        ["-f", str(work / "graph.yaml"), "--state-dir", str(work / "state"), "--no-color"],
        state=RunDir(work / "state", "watched"),
        output=work / "launcher.log",
        env=env_for_child(),
        cwd=work,
        stop_timeout_s=20,
    )


def test_a_service_that_ends_takes_the_graph_down(work: Path) -> None:
    steady = svc(work, "steady")
    quitter = svc(work, "quitter", "--exit", "3", "--after", "1.5")
    graph = graph_of(
        work,
        f"""
        steady:
          command: {steady}
        quitter:
          command: {quitter}
          restart: "no"
        """,
    )
    with graph:
        assert graph.wait_until(lambda: read_pid(work / "steady.pid"), 20, "steady")
        assert graph.problem() is None
        with pytest.raises(GraphError, match="quitter failed \\(exit 3\\) while waiting for x"):
            graph.wait_until(lambda: False, 30, "x")
        with pytest.raises(GraphError, match="not every service is running: quitter failed"):
            graph.sleep(1.0)
    assert graph.returncode == 1, (work / "launcher.log").read_text()  # a service failed
    state = RunDir(work / "state", "watched").read()
    assert state is not None and state.services["steady"].state == ServiceState.STOPPED


def test_waits_time_out_stop_early_and_stopping_sends_sigterm(work: Path) -> None:
    graph = graph_of(work, f"steady:\n  command: {svc(work, 'steady')}")
    with graph:
        with pytest.raises(GraphError, match="timed out after 1 s waiting for nothing"):
            graph.wait_until(lambda: False, 1.0, "nothing")
        stop = threading.Event()
        stop.set()
        assert graph.wait_until(lambda: False, 30, "nothing", stop=stop) is False
        flaky: Iterator[Exception | bool] = iter(
            [ValueError("not yet"), ValueError("not yet"), True]
        )

        def condition() -> bool:
            value = next(flaky)
            if isinstance(value, Exception):
                raise value
            return value

        assert graph.wait_until(condition, 10, "the third try", ignore=(ValueError,))
    assert graph.returncode in (0, -signal.SIGTERM)
    assert graph.stop() == graph.returncode  # stopping again changes nothing


def test_a_launcher_that_cannot_start_the_graph_is_a_problem(work: Path) -> None:
    graph = graph_of(work, "broken:\n  command: []")
    expected = "the launcher exited \\(2\\) while waiting for it"
    with graph, pytest.raises(GraphError, match=expected):
        graph.wait_until(lambda: False, 30, "it")
    assert graph.returncode == 2
    assert "command is an empty list" in (work / "launcher.log").read_text()
