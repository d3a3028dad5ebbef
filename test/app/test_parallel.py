"""Many recordings at once: local processes, a local Dask cluster, the same answers."""
import pytest

from conftest import CONFIG
from sea_diagnostics.app.cli import main
from sea_diagnostics.app.parallel import Runner
from sea_diagnostics.core.validation import ParameterError

PARAMS = str(CONFIG / "paper_monitor.yaml")


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Record three healthy 25 s runs (other seeds) and one with a torque-sensor bias."""
    d = tmp_path_factory.mktemp("many")
    for k in range(3):
        assert main(["record", str(d / f"healthy{k}.csv"), "--duration-s", "25",
                     "--seed", str(10 + k)]) == 0
    assert main(["record", str(d / "bias.csv"), "--duration-s", "10", "--fault-sensor",
                 "tau_sea", "--fault-magnitude", "20", "--fault-start-s", "5"]) == 0
    return d


def square(x, y=0):
    return x * x + y


def fails(x):
    if x == 2:
        raise ParameterError(f"bad task {x}")
    return x


def test_runner_keeps_the_order_here_and_in_processes():
    for jobs in (1, 2):
        assert Runner(jobs=jobs).map(square, [1, 2, 3], [0, 1, 0]) == [1, 5, 9]


def test_runner_raises_a_task_error_and_refuses_bad_jobs():
    with pytest.raises(ParameterError, match="bad task 2"):
        Runner(jobs=2).map(fails, [1, 2, 3])
    with pytest.raises(ParameterError, match=r"--jobs must be an integer >= 1, got 0"):
        Runner(jobs=0)


def test_progress_shows_on_request_only(capsys):
    Runner(jobs=1, progress=True).map(square, [1, 2], label="joints")
    assert "joints" in capsys.readouterr().err
    Runner(jobs=1).map(square, [1, 2], label="joints")  # not a terminal: nothing
    assert capsys.readouterr().err == ""


def test_analyze_many_recordings_sums_up_and_exits_with_the_worst(recordings, capsys):
    paths = [str(recordings / f"healthy{k}.csv") for k in range(2)]
    assert main(["analyze", *paths, "--params", PARAMS, "--jobs", "2"]) == 0
    out = capsys.readouterr().out
    assert f"### {paths[0]}" in out and "2 recordings: 2 healthy, 0 with a fault" in out
    bias = str(recordings / "bias.csv")
    assert main(["analyze", *paths, bias, "--params", PARAMS]) == 1
    missing = str(recordings / "missing.csv")
    assert main(["analyze", bias, missing, "--params", PARAMS]) == 2
    out = capsys.readouterr().out
    assert "1 with a fault, 1 not analysed (bad input)" in out
    assert f"error: {missing}" in out


def calibrated(recordings, tmp_path, name, *extra):
    (tmp_path / name).mkdir()
    out = tmp_path / name / "joints.yaml"  # one name: the file's header names it
    paths = [str(recordings / f"healthy{k}.csv") for k in range(3)]
    assert main(["calibrate", *paths, "--out", str(out), "--fix", "inductance",
                 "--min-fit-s", "5", "--min-heldout-s", "5", *extra]) == 0
    return out.read_text(encoding="utf-8")


def test_calibrate_gives_the_same_file_in_processes_and_on_a_dask_cluster(recordings,
                                                                          tmp_path):
    import distributed  # from requirements.txt: never skipped
    here = calibrated(recordings, tmp_path, "one.yaml", "--jobs", "1")
    assert calibrated(recordings, tmp_path, "two.yaml", "--jobs", "2") == here
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster:
        dask = calibrated(recordings, tmp_path, "dask.yaml", "--scheduler",
                          cluster.scheduler_address)
    assert dask == here
