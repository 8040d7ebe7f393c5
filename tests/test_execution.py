"""The execution layer: local processes and a real Dask LocalCluster of two workers give
the same results bit for bit; failures are reported by task and the others finish; a
lost worker's task is retried; the options are checked before anything runs."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path
from typing import Any

import cloudpickle
import pytest
import yaml

from mission_planner.cli import exit_code, main
from mission_planner.mission.builder import build_mission_from
from mission_planner.mission.formats import write_mission
from mission_planner.study import execution as exe
from mission_planner.study import experiments as ex
from mission_planner.world.scenario_file import load_scenario

from handmade import paper_zigzag_m
from helpers import MISSIONS, paper_data

distributed = pytest.importorskip("distributed")

# The workers are fresh processes that cannot import this test module: send its task
# functions by value.
cloudpickle.register_pickle_by_value(sys.modules[__name__])

TIMING = {"wall_time_s", "workers", "realtime_factor"}


@pytest.fixture(scope="module")
def cluster():
    """A real two-worker LocalCluster (one thread each), as `dask-scheduler` plus two
    `dask-worker` processes would be."""
    with distributed.LocalCluster(
        n_workers=2,
        threads_per_worker=1,
        processes=True,
        dashboard_address=":0",
        silence_logs=50,
    ) as local:
        yield local


@pytest.fixture
def dask_executor(cluster):
    spec = exe.ExecutionSpec(scheduler=cluster.scheduler_address)
    with exe.open_executor(spec, quiet=True) as executor:
        yield executor


def _without(data: Any, keys: set[str]) -> Any:
    """`data` with the timing keys removed at every depth."""
    if isinstance(data, dict):
        return {k: _without(v, keys) for k, v in data.items() if k not in keys}
    if isinstance(data, list):
        return [_without(v, keys) for v in data]
    return data


@pytest.fixture(scope="module")
def small_scenario(tmp_path_factory) -> Path:
    path = tmp_path_factory.mktemp("small") / "small.yaml"
    data = paper_data()
    data["planner"]["population"] = 12
    path.write_text(yaml.safe_dump(data))
    return path


# -- the commands through --scheduler ----------------------------------------------------


@pytest.mark.slow
def test_compare_on_a_dask_cluster_is_the_local_run_bit_for_bit(
    cluster, small_scenario, tmp_path, capsys
):
    base = [str(small_scenario), "--seeds", "2", "--generations", "4", "--no-figures"]
    runs = {
        "one": ["--workers", "1", "--quiet"],
        "two": ["--workers", "2", "--quiet"],
        "dask": ["--scheduler", cluster.scheduler_address],
    }
    for name, flags in runs.items():
        assert main(["compare", *base, *flags, "--out", str(tmp_path / name)]) == 0
    err = capsys.readouterr().err
    # The dashboard link, once.
    assert err.count("dashboard: http://") == 1 and cluster.scheduler_address in err
    tables = {name: (tmp_path / name / "compare.md").read_text() for name in runs}
    docs = {name: json.loads((tmp_path / name / "compare.json").read_text()) for name in runs}
    assert tables["one"] == tables["two"] == tables["dask"]
    assert _without(docs["one"], TIMING) == _without(docs["dask"], TIMING)
    assert _without(docs["two"], TIMING) == _without(docs["dask"], TIMING)
    assert docs["dask"]["workers"] == 2
    # Not a table of equal runs: the seeds differ, so do their best points.
    runs_cde = docs["dask"]["algorithms"]["cde"]["runs"]
    assert runs_cde[0]["genes"] != runs_cde[1]["genes"]


@pytest.mark.slow
def test_monte_carlo_on_a_dask_cluster_is_the_local_run_bit_for_bit(cluster, tmp_path):
    data = paper_data()
    data["simulation"]["guidance"] = "fillet"  # short legs-only flights (test_monte_carlo)
    scenario_file = tmp_path / "paper.yaml"
    scenario_file.write_text(yaml.safe_dump(data))
    scenario = load_scenario(scenario_file)
    mission = tmp_path / "mission.plan"
    write_mission(build_mission_from(scenario, paper_zigzag_m(scenario)), mission)
    common = ["validate", str(mission), "--scenario", str(scenario_file), "--quiet"]
    common += ["--monte-carlo", "3"]
    local, dask = tmp_path / "local", tmp_path / "dask"
    assert main([*common, "--workers", "1", "--out", str(local)]) == 0
    assert main([*common, "--scheduler", cluster.scheduler_address, "--out", str(dask)]) == 0
    a = json.loads((local / "validation.json").read_text())
    b = json.loads((dask / "validation.json").read_text())
    assert (a["monte_carlo"]["workers"], b["monte_carlo"]["workers"]) == (1, 2)
    assert _without(a, TIMING | {"mission_file"}) == _without(b, TIMING | {"mission_file"})
    assert len(b["monte_carlo"]["per_flight"]) == 3
    assert (local / "flight.csv").read_text() == (dask / "flight.csv").read_text()


@pytest.mark.slow
def test_batch_on_a_dask_cluster_writes_what_the_local_run_writes(cluster, tmp_path):
    argv = [str(MISSIONS / "paper.yaml"), "--validate", "--quiet"]
    assert main(["batch", *argv, "--workers", "1", "--out", str(tmp_path / "local")]) == 0
    flags = ["--scheduler", cluster.scheduler_address]
    assert main(["batch", *argv, *flags, "--out", str(tmp_path / "dask")]) == 0
    for name in ("mission.plan", "mission.waypoints", "mission.param", "flight.csv"):
        local = (tmp_path / "local" / "paper" / name).read_text()
        assert local == (tmp_path / "dask" / "paper" / name).read_text(), name
    assert (tmp_path / "local" / "batch.md").read_text() == (
        tmp_path / "dask" / "batch.md"
    ).read_text()


# -- the layer itself --------------------------------------------------------------------


def _setup(offset: int) -> int:
    return offset


def _add_or_raise(offset: int, x: int) -> int:
    if x == 3:
        raise ValueError(f"three is not allowed (offset {offset})")
    return x + offset


@pytest.mark.parametrize("where", ["serial", "processes", "dask"])
@pytest.mark.slow
def test_a_task_that_raises_is_reported_by_name_and_the_others_finish(where, request):
    executor = {
        "serial": lambda: exe.LocalProcesses(1),
        "processes": lambda: exe.LocalProcesses(2),
        "dask": lambda: request.getfixturevalue("dask_executor"),
    }[where]()
    seen: list[int] = []
    with pytest.raises(exe.TasksFailed) as info:
        executor.map(
            _add_or_raise,
            [(x,) for x in range(6)],
            setup=_setup,
            setup_args=(100,),
            progress=seen.append,
            describe=lambda t: f"task x={t[0]}",
        )
    failed = info.value
    assert [f.index for f in failed.failures] == [3]
    assert failed.failures[0].task == "task x=3"
    assert "ValueError: three is not allowed (offset 100)" in failed.failures[0].error
    assert "test_execution.py" in failed.failures[0].error  # where it raised
    assert failed.results == [100, 101, 102, None, 104, 105]
    assert sorted(seen) == [100, 101, 102, 104, 105]
    assert exit_code(failed) == 1 and "1 of 6 tasks failed: task x=3" in str(failed)


def test_results_come_back_in_task_order_on_every_backend(dask_executor):
    tasks = [(x,) for x in (5, 0, 4, 1)]
    for executor in (exe.LocalProcesses(1), exe.LocalProcesses(2), dask_executor):
        assert executor.map(_add_or_raise, tasks, setup=_setup, setup_args=(10,)) == [
            15,
            10,
            14,
            11,
        ]


def _die_once(marker: str, x: int) -> tuple[int, int]:
    """Kills its worker process the first time it runs (a lost worker), then returns."""
    path = Path(marker)
    if x == 0 and not path.exists():
        path.write_text("died")
        os._exit(1)
    return x, os.getpid()


def test_a_lost_workers_task_is_retried_elsewhere(cluster, dask_executor, tmp_path):
    marker = tmp_path / "died"
    results = dask_executor.map(
        _die_once, [(x,) for x in range(4)], setup=_setup, setup_args=(str(marker),)
    )
    assert marker.read_text() == "died"  # the first attempt did kill its worker
    assert [x for x, _ in results] == [0, 1, 2, 3]
    dask_executor.client.wait_for_workers(2, timeout=60)  # the nanny restarts it


@pytest.mark.slow
def test_the_scenario_travels_as_data_terrain_grid_included(dask_executor, tmp_path):
    """The workers never see the scenario file or its height-grid CSV: both are deleted
    before the runs, and the Dask runs are the local runs."""
    data = paper_data()
    data["planner"]["population"] = 12
    data["terrain"] = {"grid": {"origin": [0, 0], "spacing": 20, "file": "dem.csv"}}
    rows = [",".join(str((i * j) % 7) for j in range(6)) for i in range(6)]
    (tmp_path / "dem.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "grid.yaml").write_text(yaml.safe_dump(data))
    scenario = load_scenario(tmp_path / "grid.yaml")
    (tmp_path / "dem.csv").unlink()
    (tmp_path / "grid.yaml").unlink()
    budget = ex.Budget(generations=3)
    local = ex.run_all(scenario, ["de", "cmaes"], [1, 2], budget, workers=1)
    remote = ex.run_all(scenario, ["de", "cmaes"], [1, 2], budget, executor=dask_executor)
    key = [(r.algorithm, r.seed, r.cost, r.violation, r.genes, r.history_cost) for r in local]
    assert key == [
        (r.algorithm, r.seed, r.cost, r.violation, r.genes, r.history_cost) for r in remote
    ]


# -- the options -------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("flags", "field", "words"),
    [
        (["--workers", "2", "--scheduler", "tcp://127.0.0.1:1"], "--scheduler", "give one of"),
        (["--dask-local", "2", "--workers", "1"], "--dask-local", "give one of"),
        (["--dask-local", "0"], "--dask-local", "expected an integer >= 1"),
        (["--workers", "0"], "--workers", "expected an integer >= 1"),
        (["--scheduler", " "], "--scheduler", "scheduler address"),
    ],
)
@pytest.mark.parametrize("command", ["compare", "validate", "batch"])
def test_bad_execution_options_exit_2_before_anything_runs(
    command, flags, field, words, tmp_path, capsys
):
    out = tmp_path / "out"
    scenario = str(MISSIONS / "paper.yaml")
    argv = {
        "compare": ["compare", scenario, "--seeds", "1"],
        "validate": ["validate", "m.plan", "--scenario", scenario, "--monte-carlo", "2"],
        "batch": ["batch", scenario],
    }[command]
    assert main([*argv, *flags, "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert field in err and words in err
    assert not out.exists()


def test_without_dask_the_dask_options_say_how_to_install_it(monkeypatch, tmp_path, capsys):
    monkeypatch.setitem(sys.modules, "distributed", None)  # `import distributed` fails
    out = tmp_path / "out"
    for flags in (["--scheduler", "tcp://127.0.0.1:8786"], ["--dask-local", "2"]):
        argv = ["compare", str(MISSIONS / "paper.yaml"), *flags, "--out", str(out)]
        assert main(argv) == 2
        err = capsys.readouterr().err
        assert 'pip install "uavplan[distributed]"' in err and flags[0] in err
    assert not out.exists()


@pytest.mark.slow
def test_an_unreachable_scheduler_exits_2_before_anything_runs(monkeypatch, tmp_path, capsys):
    monkeypatch.setattr(exe, "CONNECT_TIMEOUT_S", 1)
    out = tmp_path / "out"
    argv = ["compare", str(MISSIONS / "paper.yaml"), "--seeds", "1", "--out", str(out)]
    assert main([*argv, "--scheduler", "tcp://127.0.0.1:9"]) == 2
    err = capsys.readouterr().err
    assert "cannot reach the Dask scheduler tcp://127.0.0.1:9" in err
    assert not out.exists()


@pytest.mark.slow
def test_the_cli_does_not_import_dask_unless_asked(tmp_path):
    import subprocess

    code = (
        "import sys; from mission_planner.cli import build_parser; build_parser(); "
        "print(sorted(m for m in ('dask', 'distributed') if m in sys.modules))"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, check=True, cwd=tmp_path
    )
    assert done.stdout.strip() == "[]"
