"""Sweeps: the same SPEC gives the same table with 1 or 2 local workers and on a real Dask
cluster (scheduler and two workers started here on 127.0.0.1, stopped here, bounded in time);
a killed sweep resumes and every run is there exactly once; bad SPECs are one line, exit 2."""

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from tractor_sil.cli.main import main
from tractor_sil.study.sweep.results import read_results
from tractor_sil.study.sweep.spec import load_spec, plan

ROOT = Path(__file__).resolve().parents[1]
SMALL = """name: small
scenarios: [straight, curve]
controllers: [paper, improved]
realism: [rtk]
repeats: 3
duration: 12.0
parameters:
  dynamics_node.plant_mass_scale: {uniform: [1.0, 1.3]}
initial_pose:
  yaw: {normal: [0.0, 0.05]}
thresholds: {max_path_error: 0.05}
"""


def spec_file(tmp_path: Path, text: str = SMALL, name: str = "small.yaml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def table(out: Path) -> list[dict[str, str]]:
    """The results without the wall time (the only column that may differ), in run order."""
    rows = read_results(out / "results.csv")
    return sorted(({k: v for k, v in r.items() if k != "run_wall_s"} for r in rows), key=lambda r: int(r["index"]))


def test_the_plan_is_the_specs_product_and_its_draws_are_seeded(tmp_path):
    spec = load_spec(spec_file(tmp_path))
    runs = plan(spec)
    assert len(runs) == 2 * 2 * 1 * 3
    assert len({r.run_id for r in runs}) == len(runs)
    assert plan(load_spec(spec_file(tmp_path))) == runs  # the same SPEC, the same runs
    masses = [r.overrides["dynamics_node.plant_mass_scale"] for r in runs]
    assert all(1.0 <= m <= 1.3 for m in masses) and len(set(masses)) == len(masses)
    assert [r.seed for r in runs[:3]] == [0, 1, 2]


def test_one_and_two_workers_give_identical_tables_and_a_summary(tmp_path, capsys):
    spec = spec_file(tmp_path)
    assert main(["sweep", str(spec), "--out", str(tmp_path / "one"), "--quiet"]) == 0
    assert main(["sweep", str(spec), "--workers", "2", "--out", str(tmp_path / "two")]) == 0
    out = capsys.readouterr().out
    assert "| improved | rtk | curve | 3 |" in out and "12 of 12 runs" in out
    one, two = table(tmp_path / "one"), table(tmp_path / "two")
    assert len(one) == 12 and one == two
    assert all(r["status"] in ("ok", "failed_check") for r in one)
    for name in ("summary.md", "summary.png", "results.parquet", "spec.json"):
        assert (tmp_path / "two" / name).is_file(), name
    import pyarrow.parquet as pq

    assert pq.read_table(tmp_path / "two" / "results.parquet").num_rows == 12


def test_a_sweep_row_has_the_figures_of_the_same_run_alone(tmp_path):
    from tractor_sil.study.sweep.runs import execute

    run = plan(load_spec(spec_file(tmp_path)))[4]
    assert execute(run)["path_max_after_10s"] == execute(run)["path_max_after_10s"]  # deterministic
    assert execute(run)["status"] in ("ok", "failed_check")


def test_a_dask_cluster_on_loopback_gives_the_same_table(tmp_path, dask_cluster):
    spec = spec_file(tmp_path)
    assert main(["sweep", str(spec), "--scheduler", dask_cluster, "--out", str(tmp_path / "dask"), "--quiet"]) == 0
    assert main(["sweep", str(spec), "--out", str(tmp_path / "local"), "--quiet"]) == 0
    assert table(tmp_path / "dask") == table(tmp_path / "local")


def test_an_unreachable_scheduler_is_one_line_exit_2_within_seconds(tmp_path, capsys, unused_port):
    pytest.importorskip("distributed", reason="Dask distributed is not installed")
    start = time.monotonic()
    code = main(["sweep", str(spec_file(tmp_path)), "--scheduler", f"tcp://127.0.0.1:{unused_port}",
                 "--out", str(tmp_path / "x"), "--quiet"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "cannot reach the Dask scheduler" in err[0]
    assert time.monotonic() - start < 30


LONGER = SMALL.replace("repeats: 3", "repeats: 10").replace("duration: 12.0", "duration: 25.0")


def children_of(pid: int) -> list[int]:
    """The processes whose parent is ``pid`` (Linux /proc; none elsewhere)."""
    children = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid:
            children.append(int(stat.parent.name))
    return children


def alive(pid: int) -> bool:
    """Running (not gone, and not a zombie waiting for its parent to reap it)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGKILL], ids=["SIGINT", "SIGKILL"])
def test_a_killed_sweep_resumes_and_every_run_is_there_exactly_once(tmp_path, signum):
    spec = spec_file(tmp_path, LONGER)
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "tractor_sil.cli", "sweep", str(spec), "--workers", "2",
                                "--out", str(out), "--quiet"], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               cwd=ROOT)
    deadline = time.monotonic() + 120
    while len(read_results(out / "results.csv")) < 4:  # a few runs done
        assert process.poll() is None, process.stderr.read()
        assert time.monotonic() < deadline, "no runs finished in time"
        time.sleep(0.1)
    workers = children_of(process.pid)
    assert len(workers) >= 2 or not Path("/proc").is_dir()  # the two worker processes
    process.send_signal(signum)
    code = process.wait(timeout=120)
    assert code == (130 if signum == signal.SIGINT else -signal.SIGKILL)
    deadline = time.monotonic() + 30
    while any(alive(pid) for pid in workers):  # a killed sweep leaves no workers behind
        assert time.monotonic() < deadline, f"workers {[pid for pid in workers if alive(pid)]} outlived the sweep"
        time.sleep(0.1)
    kept = read_results(out / "results.csv")
    assert 4 <= len(kept) < 40
    assert main(["sweep", str(spec), "--workers", "2", "--out", str(out), "--resume", "--quiet"]) == 0
    rows = read_results(out / "results.csv")
    ids = [r["run_id"] for r in rows]
    assert len(ids) == 40 and len(set(ids)) == 40
    assert sorted(ids) == sorted(r.run_id for r in plan(load_spec(spec)))


def test_record_failures_writes_a_bag_for_each_failing_run_only(tmp_path):
    text = SMALL.replace("repeats: 3", "repeats: 1").replace("controllers: [paper, improved]", "controllers: [paper]")
    text = text.replace("thresholds: {max_path_error: 0.05}", "thresholds: {max_time_error: 0.5}\nrecord: failures")
    assert main(["sweep", str(spec_file(tmp_path, text)), "--out", str(tmp_path / "o"), "--quiet"]) == 0
    rows = read_results(tmp_path / "o" / "results.csv")
    failing = {r["run_id"] for r in rows if r["status"] != "ok"}
    assert failing  # the paper controller's 2 m lag fails a 0.5 m time-error threshold
    bags = {p.parent.parent.name for p in (tmp_path / "o" / "bags").glob("*/bag/metadata.yaml")}
    assert bags == failing


BAD_SPECS = [
    ("unknown axis", SMALL + "vehicles: [a]\n", "unknown key 'vehicles'"),
    ("unknown controller", SMALL.replace("[paper, improved]", "[paper, lqr]"), "unknown controller 'lqr'"),
    ("unknown profile", SMALL.replace("realism: [rtk]", "realism: [moon]"), "unknown realism profile 'moon'"),
    ("unknown scenario", SMALL.replace("[straight, curve]", "[straight, spiral]"), "unknown scenario 'spiral'"),
    ("empty grid", SMALL.replace("parameters:\n", "parameters:\n  controller_node.lateral_kp0: []\n"), "an empty grid"),
    ("bad bounds", SMALL.replace("{uniform: [1.0, 1.3]}", "{uniform: [1.3, 1.0]}"), "uniform: expected low < high"),
    ("out of range", SMALL.replace("{uniform: [1.0, 1.3]}", "{uniform: [1.0, 30.0]}"), "expected a number in [0.1, 10]"),
    ("bad sigma", SMALL.replace("{normal: [0.0, 0.05]}", "{normal: [0.0, -1]}"), "normal: expected a sigma > 0"),
    ("unknown parameter", SMALL.replace("plant_mass_scale", "plant_mass"), "unknown parameter 'dynamics_node.plant_mass'"),
    ("bad repeats", SMALL.replace("repeats: 3", "repeats: 0"), "'repeats': expected an integer in [1, 100000]"),
    ("bad record", SMALL + "record: some\n", "'record': expected one of none, failures, all"),
    ("not a distribution", SMALL.replace("{uniform: [1.0, 1.3]}", "{beta: [1, 2]}"), "expected a list (a grid) or one of"),
]


@pytest.mark.parametrize(("name", "text", "expected"), BAD_SPECS, ids=[b[0] for b in BAD_SPECS])
def test_bad_specs_are_one_line_exit_2_and_write_nothing(tmp_path, capsys, name, text, expected):
    out = tmp_path / "out"
    assert main(["sweep", str(spec_file(tmp_path, text)), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and expected in err[0] and "small.yaml" in err[0], err
    assert not out.exists()


def test_the_example_specs_are_valid():
    for path in sorted((ROOT / "config" / "sweeps").glob("*.yaml")):
        assert plan(load_spec(path)), path
    assert len(plan(load_spec(ROOT / "config" / "sweeps" / "quick.yaml"))) == 24


def test_results_csv_columns_are_documented():
    from tractor_sil.study.sweep.spec import COLUMNS

    docs = (ROOT / "docs" / "sweeps.md").read_text()
    missing = [column for column in COLUMNS if f"`{column}`" not in docs]
    assert not missing
