"""Shared fixtures of the graph-level tests: one recorded run of the main job, a Dask cluster
on loopback."""

import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Iterator
from pathlib import Path

import pytest

from tractor_sil.cli.main import main


@pytest.fixture(scope="session")
def main_job_run(tmp_path_factory) -> Path:
    """`tractor-sil run --scenario n_shape` (the README's main job) into a temporary folder."""
    out = tmp_path_factory.mktemp("main_job") / "run"
    assert main(["run", "--scenario", "n_shape", "--out", str(out), "--quiet"]) == 0
    return out


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def wait_for_port(port: int, process: subprocess.Popen, timeout: float) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"the Dask scheduler exited: {process.stderr.read() if process.stderr else ''}")
        with socket.socket() as sock:
            if sock.connect_ex(("127.0.0.1", port)) == 0:
                return
        time.sleep(0.1)
    pytest.fail(f"the Dask scheduler did not open 127.0.0.1:{port} within {timeout} s")


@pytest.fixture
def unused_port() -> int:
    """A loopback port nothing listens on (for an unreachable scheduler)."""
    return free_port()


@pytest.fixture
def dask_cluster() -> Iterator[str]:
    """A Dask scheduler and two one-thread workers on 127.0.0.1, started here and stopped after
    the test (bounded in time): the scheduler's address."""
    pytest.importorskip("distributed", reason="Dask distributed is not installed (requirements-test.txt has it)")
    from distributed import Client

    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
    scheduler = subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
                                  "--port", str(port), "--no-dashboard", "--no-show"],
                                 stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True, env=env)
    workers = []
    try:
        wait_for_port(port, scheduler, timeout=60)
        for _ in range(2):
            workers.append(subprocess.Popen([sys.executable, "-m", "distributed.cli.dask_worker", address,
                                             "--host", "127.0.0.1", "--nthreads", "1", "--nworkers", "1",
                                             "--no-dashboard", "--no-nanny"],
                                            stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env))
        with Client(address, timeout=30) as client:
            client.wait_for_workers(2, timeout=90)
        yield address
    finally:
        for process in [*workers, scheduler]:
            process.terminate()
        for process in [*workers, scheduler]:
            try:
                process.wait(timeout=30)
            except subprocess.TimeoutExpired:
                process.kill()


def rewrite_bag(bag: Path, out: Path, *, log_time=None, keep=None, transform=None) -> Path:
    """A copy of ``bag`` with new log times (``log_time(topic, index, t)``), without the
    messages ``keep(topic, index)`` refuses, as a recorder on a live graph would write it, and
    with each message ``transform(topic, message)`` changed in place."""
    # rosbags where used: the ROS tests run these fixtures' module under the ROS Python, without it
    from rosbags.rosbag2 import Reader, StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    types = get_typestore(Stores.ROS2_JAZZY)
    with Reader(bag) as reader, Writer(out, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        connections = {c.topic: writer.add_connection(c.topic, c.msgtype, typestore=types) for c in reader.connections}
        seen: dict[str, int] = {}
        for connection, t, raw in reader.messages():
            index = seen[connection.topic] = seen.get(connection.topic, -1) + 1
            if keep is not None and not keep(connection.topic, index):
                continue
            stamp = log_time(connection.topic, index, t) if log_time is not None else t
            if transform is not None:
                message = types.deserialize_cdr(raw, connection.msgtype)
                transform(connection.topic, message)
                raw = types.serialize_cdr(message, connection.msgtype)
            writer.write(connections[connection.topic], stamp, raw)
    return out


@pytest.fixture
def rewrite():
    """:func:`rewrite_bag`: a bag copied as a live recorder, or a driver of its own, would write it."""
    return rewrite_bag


def rename_joints(topic: str, message) -> None:
    """As a driver of its own names them: joints ``steer_fl`` and ``wheel_rl``, and the
    controller's steering_joint and wheel_joint in the bag's identity saying so."""
    if topic == "/tractor/joint_states":
        message.name = [{"front_steer": "steer_fl", "rear_wheel": "wheel_rl"}[n] for n in message.name]
    elif topic == "/tractor/parameters":
        document = json.loads(message.data)
        if document["node"] == "controller_node":
            document["parameters"].update(steering_joint="steer_fl", wheel_joint="wheel_rl")
            message.data = json.dumps(document)


@pytest.fixture
def drivers_joint_names():
    """:func:`rename_joints`, a ``transform`` for :func:`rewrite_bag`."""
    return rename_joints
