"""``wingman ps``'s table: one row per process, and the drones each one holds."""

from __future__ import annotations

from services.launcher.cmd_ps import drones_cell, table
from services.launcher.state import RunState, ServiceRecord, ServiceState


def test_the_table_names_the_drones_of_each_process() -> None:
    fifty = [f"d{i}" for i in range(1, 51)]
    state = RunState(
        project="lab",
        compose_file="/x/compose.yaml",
        launcher_pid=1,
        started_at=0.0,
        sim=True,
        prefix="wingman",
        drones=fifty,
        log_dir="/x/logs",
        running=True,
        updated_at=0.0,
        services={
            "router": ServiceRecord(state=ServiceState.RUNNING, pid=10, started_at=0.0),
            "gateway-d1": ServiceRecord(
                state=ServiceState.RUNNING, pid=11, started_at=0.0, drones=["d1"]
            ),
            "controller-g1": ServiceRecord(
                state=ServiceState.RUNNING, pid=12, started_at=0.0, drones=fifty[:25]
            ),
        },
    )
    lines = table(state, running=True, now=65.0).splitlines()
    assert lines[0].split() == ["SERVICE", "STATE", "HEALTH", "PID", "RESTARTS", "UPTIME", "DRONES"]
    rows = {line.split()[0]: line.split() for line in lines[1:]}
    assert rows["router"][-1] == "-"
    assert rows["gateway-d1"][-1] == "d1"
    assert rows["controller-g1"][-2:] == ["d1..d25", "(25)"]
    assert rows["controller-g1"][5] == "1m05s"


def test_drones_cell_lists_a_few_and_counts_many() -> None:
    assert drones_cell([]) == "-"
    assert drones_cell(["d1", "d2", "d3"]) == "d1,d2,d3"
    assert drones_cell([f"d{i}" for i in range(1, 6)]) == "d1..d5 (5)"
