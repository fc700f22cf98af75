"""Recordings survive: Ctrl-C and SIGTERM close the bag; after SIGKILL the complete chunks stay
readable and `tractor-sil report` reindexes the bag. Real subprocesses, real signals."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from rosbags.rosbag2 import Reader

from tractor_sil.cli.main import main
from tractor_sil.record.bag import scan_mcap

CHUNK = 1 << 20  # rosbags closes an MCAP chunk once it exceeds 1 MiB


def start_run(out: Path) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "tractor_sil.cli", "run", "--scenario", "n_shape", "--out", str(out), "--quiet", "--no-plots"],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )


def wait_for_bytes(path: Path, size: int, process: subprocess.Popen, timeout: float = 60.0) -> int:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"the run ended before the bag reached {size} bytes: {process.stderr.read()}")
        if path.exists() and path.stat().st_size >= size:
            return path.stat().st_size
        time.sleep(0.02)
    pytest.fail(f"{path} did not reach {size} bytes within {timeout} s")


def complete_chunk_bytes(path: Path) -> int:
    import struct

    from mcap.exceptions import McapError
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    total = 0
    with open(path, "rb") as stream:
        try:
            for record in StreamReader(stream, emit_chunks=True).records:
                if isinstance(record, Chunk):
                    total += len(record.data)
        except (McapError, EOFError, ValueError, struct.error):
            pass  # the chunk being written when the run was killed: expected to be partial
    return total


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_interrupted_run_closes_the_bag_and_marks_the_metrics(tmp_path, signum):
    out = tmp_path / "run"
    process = start_run(out)
    wait_for_bytes(out / "bag" / "bag.mcap", 2 * CHUNK, process)
    process.send_signal(signum)
    _, stderr = process.communicate(timeout=60)
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["interrupted"] is True
    assert 0 < metrics["sim_time_s"] < 400
    with Reader(out / "bag") as reader:  # metadata.yaml and the MCAP summary are both there
        counts = {c.topic: c.msgcount for c in reader.connections}
    assert counts["/tractor/odom"] == metrics["message_counts"]["/tractor/odom"]


def test_killed_run_keeps_its_complete_chunks_and_report_reindexes_it(tmp_path, capsys):
    out = tmp_path / "run"
    process = start_run(out)
    mcap = out / "bag" / "bag.mcap"
    wait_for_bytes(mcap, 3 * CHUNK, process)
    os.kill(process.pid, signal.SIGKILL)
    process.wait(timeout=30)
    size = mcap.stat().st_size
    assert not (out / "bag" / "metadata.yaml").exists()
    scan = scan_mcap(mcap)
    kept = sum(scan.counts.values())
    print(f"SIGKILL at {size} bytes: kept {kept} messages up to t = {scan.end_ns / 1e9:.1f} s ({scan.problem or 'clean end'})")
    assert not scan.complete
    assert kept > 0 and scan.counts["/tractor/odom"] > 0
    # Every chunk that was completely written is kept: at most the last, partial chunk is lost.
    complete_bytes = complete_chunk_bytes(mcap)
    print(f"complete chunks hold {complete_bytes} of {size} bytes")
    assert complete_bytes >= size - 2 * CHUNK  # a chunk is > 1 MiB by at most one message
    assert main(["report", str(out / "bag"), "--out", str(tmp_path / "report")]) == 0
    err = capsys.readouterr().err
    assert "reindexed" in err and "ends early" in err
    assert (out / "bag" / "metadata.yaml").exists()
    report = json.loads((tmp_path / "report" / "metrics.json").read_text())
    assert report["message_counts"]["/tractor/odom"] == scan.counts["/tractor/odom"]
    # The run's identity is in the bag itself (/tractor/parameters), not only in metadata.yaml.
    assert (report["scenario"], report["controller"], report["model"]) == ("n_shape", "paper", "dynamic")
