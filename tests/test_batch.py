"""Batch discovery: local pools and a real Dask LocalCluster give the same rows."""

from __future__ import annotations

import importlib.util
import json
import math

import numpy as np
import pytest
from click.testing import CliRunner

from orbitsr.batch import batch, plan
from orbitsr.cli import main
from orbitsr.io import open_run, write_run
from orbitsr.sim import load_case, simulate

requires_dask = pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None,
    reason="requires dask distributed (pip install 'orbitsr[distributed]')",
)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    folder = tmp_path_factory.mktemp("batch")
    paths = []
    for name, seconds, seed in (("grc-rated", 300.0, 1), ("grc-p200kN", 120.0, 2)):
        case = load_case(name)
        case.operating.speed_variation = 0.01 if seed == 1 else 0.0
        paths.append(
            str(write_run(simulate(case, seconds=seconds, seed=seed).run, folder / f"{name}.h5"))
        )
    bad = folder / "broken.h5"
    bad.write_bytes(b"not hdf5")
    return paths, str(bad)


def strip(rows):
    return json.loads(json.dumps(rows, default=str))


def test_windows_of_a_run(runs):
    paths, _ = runs
    tasks = plan(paths, window_s=60.0)
    assert [t.window for t in tasks if t.path == paths[0]] == [0, 1, 2, 3, 4]
    assert [t.window for t in tasks if t.path == paths[1]] == [0, 1]
    overlapping = plan(paths[:1], window_s=60.0, step_s=30.0)
    assert len(overlapping) == 9


def test_phases_refer_to_the_runs_start_across_windows(runs):
    paths, _ = runs
    result = batch(paths[:1], window_s=60.0, workers=1)
    phases = [r["components"]["main_shaft_2p"]["phase_rad"] for r in result.rows]
    spread = max(abs(math.remainder(p - phases[0], 2 * math.pi)) for p in phases)
    assert spread < 0.01  # the varying-speed run's 2p keeps its phase window to window
    amps = [r["components"]["carrier_1p"]["backward_amplitude_m"] for r in result.rows]
    assert np.std(amps) / np.mean(amps) < 0.01


def test_a_failing_run_does_not_stop_the_others(runs):
    paths, bad = runs
    result = batch([paths[1], bad], workers=1)
    assert len(result.failures) == 1 and "not an HDF5 file" in result.failures[0]["error"]
    assert result.rows[0]["error"] is None and "carrier_1p" in result.rows[0]["components"]
    assert "failed" in result.notes[0]


def test_two_workers_give_the_same_rows_as_one(runs):
    paths, _ = runs
    one = batch(paths, window_s=60.0, workers=1)
    two = batch(paths, window_s=60.0, workers=2)
    assert strip(one.rows) == strip(two.rows)


@requires_dask
def test_dask_local_cluster_gives_the_same_rows(runs):
    from distributed import LocalCluster

    paths, _ = runs
    local = batch(paths, window_s=60.0, workers=1)
    with LocalCluster(
        n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1", dashboard_address=None
    ) as cluster:
        remote = batch(paths, window_s=60.0, scheduler=cluster.scheduler_address)
    assert remote.scheduler.startswith("dask tcp://127.0.0.1")
    assert strip(remote.rows) == strip(local.rows)


def test_unreachable_scheduler_is_a_clear_error():
    if importlib.util.find_spec("distributed") is None:
        pytest.skip("requires dask distributed")
    from orbitsr.batch import _dask
    from orbitsr.exceptions import OrbitsrError

    with pytest.raises(OrbitsrError, match="cannot reach the Dask scheduler"):
        _dask([], "tcp://127.0.0.1:1", None)


def test_trends_and_window_reading(runs):
    paths, _ = runs
    result = batch(paths, window_s=60.0, workers=1)
    trends = result.trends()
    assert set(trends["run"]) == set(paths)
    named = {"forward_amplitude_m", "backward_amplitude_m", "larger_whirl", "larger_amplitude_m"}
    assert {"component", "start_s", "rpm", *named} <= set(trends.columns)
    # issue 27: the CSV's amplitude was the forward whirl (nm) beside the terminal's 53 µm
    one_p = trends[trends.component == "carrier_1p"]
    assert (one_p.larger_whirl == "backward").all()
    assert (one_p.larger_amplitude_m == one_p.backward_amplitude_m).all()
    assert (one_p.larger_amplitude_m > 100 * one_p.forward_amplitude_m).all()
    assert ",22.1," in trends.to_csv(index=False)  # not 22.099999999999998
    window = open_run(paths[0], window=(6000, 12000))
    assert window.n_samples == 6000
    full = open_run(paths[0])
    np.testing.assert_array_equal(window.sun_y, full.sun_y[6000:12000])


def test_batch_cli(runs, tmp_path):
    paths, bad = runs
    out, csv = tmp_path / "b.json", tmp_path / "b.csv"
    result = CliRunner().invoke(
        main,
        [
            "batch",
            *paths,
            bad,
            "--window",
            "60",
            "--workers",
            "2",
            "--json",
            str(out),
            "--csv",
            str(csv),
            "--report",
            str(tmp_path / "rep"),
        ],
    )
    # partial failure: the others written, one Error: line per failure, exit code 1
    assert result.exit_code == 1, result.output
    doc = json.loads(out.read_text())
    assert doc["schema"] == "orbitsr.batch/1" and doc["n_tasks"] == 8 and doc["n_failed"] == 1
    assert "Error: " in result.output and csv.read_text().startswith("run,window")
    assert '<section id="batch">' in (tmp_path / "rep" / "batch.html").read_text()


def test_batch_with_every_run_failing_writes_nothing_and_an_unknown_engine_fails_first(
    tmp_path,
):
    bad = tmp_path / "bad.h5"
    bad.write_bytes(b"not hdf5")
    csv = tmp_path / "trends.csv"
    csv.write_text("previous\n")
    result = CliRunner().invoke(main, ["batch", str(bad), "--csv", str(csv)])
    assert result.exit_code == 2 and "every run failed" in result.output
    assert csv.read_text() == "previous\n"
    result = CliRunner().invoke(main, ["batch", str(bad), "--engine", "embeded"])
    assert result.exit_code == 2 and "embedded" in result.output  # Did you mean ...?
    assert "component amplitude" not in result.output


@pytest.mark.parametrize(
    ("extra", "words"),
    [
        (["--window", "1e-9"], ["--window 1e-09 s holds 0 samples", "at least 100"]),
        (["--window", "60", "--step", "1e-6"], ["--step 1e-06 s is less than one sample"]),
        (["--scheduler", "garbage"], ["'garbage' is not a Dask scheduler address", "tcp://"]),
    ],
)
def test_absurd_batch_options_are_one_clear_error(runs, tmp_path, extra, words):
    paths, _ = runs
    if "--scheduler" in extra and importlib.util.find_spec("distributed") is None:
        pytest.skip("requires dask distributed")
    result = CliRunner().invoke(main, ["batch", paths[1], *extra, "--json", str(tmp_path / "o")])
    assert result.exit_code == 2, result.output
    line = result.output.strip().splitlines()[-1]
    assert line.startswith("Error: ") and "unexpected" not in line
    for w in words:
        assert w in line, (w, line)
    assert not (tmp_path / "o").exists()


@pytest.mark.skipif(
    importlib.util.find_spec("distributed") is None, reason="requires dask distributed"
)
def test_a_result_lost_with_its_worker_is_a_row_that_names_the_cluster(monkeypatch):
    """A task can finish and its worker die before handing the result over (CI, 2026-12-19:
    the row read 'Dask lost the result (timed out after 30 s.)', unlike every other lost task).
    """
    import distributed

    import orbitsr.batch as batch_module

    class Future:
        def __init__(self, key, row):
            self.key, self.status, self._row = key, "finished", row

        def result(self, timeout=None):
            if self._row is None:
                raise TimeoutError("timed out after 30 s.")
            return self._row

    class Client:
        def map(self, fn, tasks, pure=False):
            return [Future(k, None if k == 1 else {"window": k}) for k in range(len(tasks))]

    monkeypatch.setattr(distributed, "wait", lambda fs, **kw: (set(fs), set()))
    tasks = [batch_module.Task("r.h5", 0, 100, w, 100.0, 0.0) for w in range(3)]
    rows = batch_module._collect(Client(), tasks, None)
    assert rows[0] == {"window": 0} and rows[2] == {"window": 2}
    assert rows[1]["window"] == 1 and rows[1]["start_s"] == 0.0 and rows[1]["end_s"] == 1.0
    assert rows[1]["error"].startswith("the Dask cluster lost this task (its result was on a")
    assert "TimeoutError: timed out after 30 s." in rows[1]["error"]
