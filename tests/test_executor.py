"""The executor seam: the local pool and Ray give the same bits; Ctrl-C, lost workers, bad flags.

One local Ray (2 CPUs, no dashboard) serves the whole module; it is started once and shut down
after the last test. Nothing is mocked: the Ray tests run real tasks in real Ray workers, kill
real worker processes and send a real SIGINT to a real ``etc-mujoco`` process.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from subprocess_cli import ctrl_c_group

from etc_mujoco import cli, config as C
from etc_mujoco.errors import ConfigError
from etc_mujoco.montecarlo import run_replicas
from etc_mujoco.runtime.executor import RAY_LOOPBACK_ENV, ExecutorError, LocalExecutor, RayExecutor

os.environ.setdefault(*RAY_LOOPBACK_ENV)  # the module's own local Ray listens on loopback only
ray = pytest.importorskip("ray")  # the [ray] extra; CI installs it (.ci/run)

pytestmark = pytest.mark.filterwarnings("ignore::etc_mujoco.errors.ParameterConditionWarning")


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray for the module; the tests' own job functions travel by value."""
    started = not ray.is_initialized()
    if started:
        ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    ray.cloudpickle.register_pickle_by_value(sys.modules[__name__])
    yield ray.get_runtime_context().gcs_address
    if started:
        ray.shutdown()


def _cfg(**over):
    o = {"sim.duration": 0.6, "sim.seed": 20, "metrics.settle_after": 0.2, "record.mcap": False, "record.rerun": False}
    o.update(over)
    return C.load(None, preset="paper", overrides=o)


FIELDS = ("replicas", "e2", "z2", "rate", "value_rate", "rms", "max_e", "diverged")


def test_montecarlo_replicas_identical_on_every_executor(local_ray):
    """Same bits from one process, two pool processes and Ray tasks, with three batchings."""
    cfg = _cfg()
    one = run_replicas(cfg, 4, workers=1)  # one batch of 4, in this process
    runs = {
        "pool, 2 workers, batches of 2": run_replicas(cfg, 4, executor=LocalExecutor(2), batch=2),
        "ray, batches of 1": run_replicas(cfg, 4, executor=RayExecutor(quiet=True), batch=1),
        "ray, 1 worker, batches of 3": run_replicas(cfg, 4, executor=RayExecutor(workers=1, quiet=True), batch=3),
    }
    assert np.all(np.isfinite(one.rms)) and np.all(one.max_e > 0)
    for name, other in runs.items():
        for f in FIELDS:
            np.testing.assert_array_equal(getattr(one, f), getattr(other, f), err_msg=f"{name}: {f}")


def test_montecarlo_csv_bytes_identical_local_and_ray(local_ray, tmp_path):
    """The done-when check, small: ``montecarlo --executor ray`` writes the local pool's CSV bytes."""
    common = [
        "montecarlo",
        "--seeds",
        "5",
        "--duration",
        "0.6",
        "--seed",
        "3",
        "--quiet",
        "--set",
        "metrics.settle_after=0.2",
    ]
    assert cli.main([*common, "--workers", "2", "--out", str(tmp_path / "local")]) == 0
    assert (
        cli.main(
            [*common, "--executor", "ray", "--ray-address", local_ray, "--batch", "1", "--out", str(tmp_path / "ray")]
        )
        == 0
    )
    (a,), (b,) = (tmp_path / "local").iterdir(), (tmp_path / "ray").iterdir()
    for f in ("montecarlo.csv", "followers.csv"):
        assert (a / f).read_bytes() == (b / f).read_bytes(), f
    assert len((a / "montecarlo.csv").read_text().splitlines()) == 1 + 60  # header + 0.6 s / 10 ms


def test_sweep_rows_identical_local_and_ray(local_ray, tmp_path):
    from etc_mujoco.experiments.sweep import sweep

    base = _cfg(**{"sim.duration": 0.4})
    grid = {"controller.lam": [5.2, 40.0], "controller.zeta": [1.2, 15.0]}
    _, a = sweep(base, grid, parent=tmp_path, workers=1, progress=False, plot=False)
    _, b = sweep(base, grid, parent=tmp_path, progress=False, plot=False, executor=RayExecutor(quiet=True))
    assert repr(a) == repr(b)
    assert len({r["events_mean"] for r in a}) > 1  # the points really differ


# ---------------------------------------------------------------- lost workers and job errors


def _die_once(job: tuple[str, int]) -> int:
    """Kills its own worker process the first time it runs (a real lost worker), then succeeds."""
    marker, value = job
    if not os.path.exists(marker):
        Path(marker).write_text("died once")
        os._exit(1)
    return value * 10


def _always_die(job: int) -> int:
    os._exit(1)


def _bad_job(job: int) -> int:
    if job == 2:
        raise ConfigError(f"job {job} is bad")
    return job


def test_lost_ray_worker_is_retried(local_ray, tmp_path):
    jobs = [(str(tmp_path / f"m{i}"), i) for i in range(3)]
    assert RayExecutor(quiet=True).map(_die_once, jobs, "t", progress=False) == [0, 10, 20]
    assert all((tmp_path / f"m{i}").exists() for i in range(3))  # every job really lost its first worker


def test_lost_ray_worker_beyond_retries_is_reported(local_ray):
    with pytest.raises(ExecutorError, match=r"job 1 of 1 lost its Ray worker 2 times"):
        RayExecutor(retries=1, quiet=True).map(_always_die, [0], "t", progress=False)


def test_job_exception_reaches_the_caller_as_itself(local_ray):
    for ex in (LocalExecutor(1), LocalExecutor(2), RayExecutor(quiet=True)):
        with pytest.raises(ConfigError, match="job 2 is bad"):
            ex.map(_bad_job, [0, 1, 2, 3], "t", progress=False)


# ---------------------------------------------------------------- Ctrl-C and flags


def test_ctrl_c_cancels_ray_tasks_and_exits_130(local_ray, tmp_path):
    """SIGINT to an ``etc-mujoco montecarlo --executor ray`` on the shared local Ray: exit 130 and
    the cluster's CPUs are free again (its tasks were cancelled, not left running 120 s runs)."""
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "etc_mujoco",
            "montecarlo",
            "--seeds",
            "4",
            "--batch",
            "2",
            "--duration",
            "120",
            "--executor",
            "ray",
            "--ray-address",
            local_ray,
            "--out",
            str(tmp_path),
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and ray.available_resources().get("CPU", 0) > 0:
        time.sleep(0.3)  # wait until both tasks hold a CPU
    assert ray.available_resources().get("CPU", 0) == 0, "the tasks never started"
    time.sleep(1.0)
    err = ctrl_c_group(proc)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline and ray.available_resources().get("CPU", 0) < 2:
        time.sleep(0.3)
    assert ray.available_resources().get("CPU", 0) == 2, "Ray tasks still running after Ctrl-C"
    assert not list(tmp_path.iterdir()), "an interrupted Monte Carlo wrote a result directory"


@pytest.mark.parametrize(
    "argv,msg",
    [
        (["--ray-address", "auto"], "--ray-address 'auto' needs --executor ray"),
        (["--workers", "0"], "--workers must be >= 1, got 0"),
        (["--executor", "ray", "--ray-address", " "], "--ray-address must not be empty"),
    ],
)
def test_bad_executor_flags_are_one_line_exit_2(tmp_path, capsys, argv, msg):
    rc = cli.main(["montecarlo", "--seeds", "2", "--duration", "0.2", "--out", str(tmp_path), *argv])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and msg in err and len(err.splitlines()) == 1, err
    assert not list(tmp_path.iterdir())
