"""The graph as a ROS user starts it: `scripts/launch_sil.sh` and `ros2 launch tractor_sil
sil.launch.py` on a real ROS 2 Jazzy install, against a colcon overlay of src/ (as
`scripts/test.sh` builds it). Skipped, with the reason, where ROS 2 is not there.

Every wait is on a condition (a line in the launcher's output, a process ending), bounded in
time; nothing sleeps for a fixed time. Report and replay run through the `tractor-sil` CLI of
the project's venv ($TRACTOR_SIL_CLI), since the ROS Python need not have rosbags.
"""

from __future__ import annotations

import bisect
import json
import os
import re
import select
import shutil
import signal
import subprocess
import threading
import time
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
LAUNCHER = ROOT / "scripts" / "launch_sil.sh"

pytest.importorskip("rclpy", reason="rclpy is not installed (needs a ROS 2 Jazzy install); the graph is covered without ROS")
if shutil.which("ros2") is None:
    pytest.skip("ros2 is not on PATH (source /opt/ros/jazzy/setup.bash)", allow_module_level=True)
if subprocess.run(["ros2", "pkg", "prefix", "tractor_sil"], capture_output=True, check=False).returncode != 0:
    pytest.skip("the tractor_sil packages are not in the ROS environment (colcon build, source install/setup.bash)",
                allow_module_level=True)
CLI = os.environ.get("TRACTOR_SIL_CLI") or str(ROOT / ".venv" / "bin" / "tractor-sil")
if not Path(CLI).exists():
    pytest.skip(f"no tractor-sil CLI with rosbags at {CLI} (set TRACTOR_SIL_CLI)", allow_module_level=True)

TOPICS = ["/tractor/odom", "/tractor/joint_states", "/tractor/reference", "/tractor/reference_twist",
          "/tractor/planned_path", "/tractor/cmd/drive", "/tractor/cmd/steer", "/tractor/controller/status",
          "/clock", "/tf", "/tractor/controller/command_log", "/tractor/parameters", "/tractor/ground_truth/odom"]


class Launched:
    """A launcher process whose output is collected line by line, to wait on."""

    def __init__(self, command: list[str], cwd: Path, env: dict[str, str] | None = None) -> None:
        self.lines: list[str] = []
        self.process = subprocess.Popen(command, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                        stdin=subprocess.DEVNULL, text=True, env={**os.environ, **(env or {})})
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.process.stdout is not None
        for line in self.process.stdout:
            self.lines.append(line.rstrip("\n"))

    def wait_for(self, text: str, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if any(text in line for line in self.lines):
                return
            if self.process.poll() is not None:
                break
            time.sleep(0.05)
        self.kill()
        pytest.fail(f"no line with {text!r} within {timeout} s; output:\n" + "\n".join(self.lines[-40:]))

    def finish(self, timeout: float) -> int:
        try:
            code = self.process.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            self.kill()
            pytest.fail(f"did not end within {timeout} s; output:\n" + "\n".join(self.lines[-40:]))
        self._reader.join(timeout=5)
        return code

    def kill(self) -> None:
        if self.process.poll() is None:
            self.process.kill()
        subprocess.run(["pkill", "-KILL", "-f", "tractor_sil_test_graph"], check=False)

    @property
    def text(self) -> str:
        return "\n".join(self.lines)


def still_running(pattern: str) -> list[str]:
    found = subprocess.run(["pgrep", "-af", pattern], capture_output=True, text=True, check=False).stdout
    return [line for line in found.splitlines() if "pgrep" not in line]


def signal_the_controller(workdir: Path, signum: int, launch: subprocess.Popen | None = None) -> None:
    """Send ``signum`` to the controller node's process (not its `ros2 run`); of a ``launch``
    (`ros2 launch`, whose nodes' command lines do not name the test's folder): its child."""
    if launch is None:
        running = still_running(str(workdir))
    else:
        running = subprocess.run(["pgrep", "-a", "-P", str(launch.pid)], capture_output=True, text=True,
                                 check=False).stdout.splitlines()
    victims = [line for line in running if "controller_node" in line and "ros2 run" not in line]
    assert victims, running
    for line in victims:
        os.kill(int(line.split()[0]), signum)


def cli(*args: str) -> subprocess.CompletedProcess:
    """The venv's tractor-sil, on its own code: without the ROS environment's PYTHONPATH."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "AMENT_PREFIX_PATH")}
    return subprocess.run([CLI, *args], capture_output=True, text=True, check=False, timeout=300, env=env)


@pytest.fixture
def workdir(tmp_path):
    # The path names every process of the test (bag and parameter files), so that leftovers
    # can be found by name, and so that a failing test can clean up after itself.
    folder = tmp_path / "tractor_sil_test_graph"
    folder.mkdir()
    yield folder
    for line in still_running(str(folder)):
        os.kill(int(line.split()[0]), signal.SIGKILL)


def test_launcher_runs_the_scenario_stops_by_itself_and_the_bag_reports_and_replays(workdir):
    bag = workdir / "run" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--duration", "20", "straight", str(bag)], ROOT)
    code = launched.finish(timeout=180)
    assert code == 0, launched.text
    assert "straight done" in launched.text and "bag closed" in launched.text
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"
    info = subprocess.run(["ros2", "bag", "info", str(bag)], capture_output=True, text=True, check=False, timeout=60)
    assert info.returncode == 0, info.stderr
    for topic in TOPICS:
        assert topic in info.stdout, f"{topic} not in the bag:\n{info.stdout}"

    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    # The bag says what it is (/tractor/parameters), recorded from the live graph.
    assert (metrics["scenario"], metrics["controller"], metrics["model"]) == ("straight", "paper", "dynamic")
    sim = metrics["sim_time_s"]
    assert 19.5 < sim < 30.0
    counts = metrics["message_counts"]
    for topic in ("/tractor/odom", "/tractor/joint_states", "/tractor/cmd/drive", "/tractor/cmd/steer", "/tf",
                  "/tractor/ground_truth/odom"):
        assert counts[topic] / sim == pytest.approx(50.0, rel=0.03), topic
    # The planner ends the run at 20 s; the others run on until the launcher stops them.
    assert counts["/tractor/reference"] / 20.0 == pytest.approx(50.0, rel=0.03)
    assert counts["/tractor/controller/status"] / sim == pytest.approx(10.0, rel=0.05)
    assert counts["/tractor/parameters"] == 3 and counts["/tractor/planned_path"] == 1
    # A figure, not a check: the receive times of a recorder on a loaded machine say as much
    # about the machine as about the controller.
    latency = metrics["odometry_to_command_latency_ms"]
    print(f"odometry -> command latency at 50 Hz: p50 {latency['p50']:.2f} ms, p99 {latency['p99']:.2f} ms, n {latency['n']}")
    # Event-driven, whatever the load: every command answers exactly one odometry message, the
    # one its log entry names, from the first odometry on, and none came from the watchdog
    # timer once odometry flowed.
    answers = metrics["command_answers"]
    print(f"command answers: {answers}")
    assert answers["odometry"] == counts["/tractor/controller/command_log"] - answers["watchdog_before_first_answer"]
    assert answers["odometry"] > 900
    assert answers["watchdog_after_first_answer"] == 0 and answers["answered_twice"] == 0
    assert answers["first_odometry_unanswered"] == 0

    replay = cli("replay", str(bag), "--tolerance", "1e-6")
    print(replay.stdout)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    compared = int(replay.stdout.split("recomputed ")[1].split()[0])
    assert counts["/tractor/controller/command_log"] - 2 <= compared <= counts["/tractor/controller/command_log"]


def test_an_excitation_bag_of_the_live_graph_identifies_on_the_stamps_clock(workdir):
    """ros2 bag record writes the commands at its wall-clock receive times while the graph
    stamps its joints and odometry in simulated time; identify times the commands by the
    command log's controller clock (a crash or a dead time of decades before)."""
    bag = workdir / "excitation" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--rtf", "2", "--duration", "30", "--program", "steering",
                         "--realism", "field", "straight", str(bag)], ROOT)
    assert launched.finish(timeout=180) == 0, launched.text
    identified = cli("identify", str(bag), "--out", str(workdir / "identified"))
    assert identified.returncode == 0, identified.stdout + identified.stderr
    estimates = json.loads((workdir / "identified" / "identify.json").read_text())["parameters"]
    dead_time = estimates["steer_dead_time"]
    # The field tractor's 0.1 s, and the graph's own latency to the plant's next physics step
    # on top (about 10 ms at real time; more on a loaded machine).
    assert dead_time["identified"] and 0.09 < dead_time["value"] < 0.2, dead_time


def test_ctrl_c_twice_while_stopping_closes_the_bag_and_leaves_nothing_running(workdir):
    bag = workdir / "run" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--until-stopped", "curve", str(bag)], ROOT)
    launched.wait_for("starting", timeout=60)
    # While it runs: a `ros2 param dump` of the three nodes is a parameter file the runner accepts.
    # Without the ros2 daemon (it would outlive the test): each dump discovers the node itself.
    dumped = [subprocess.run(["ros2", "param", "dump", "--no-daemon", "--timeout", "30", f"/{node}"], capture_output=True,
                             text=True, check=False, timeout=60)
              for node in ("dynamics_node", "planner_node", "controller_node")]
    assert all(d.returncode == 0 for d in dumped), [d.stderr for d in dumped]
    dump = workdir / "dump.yaml"
    dump.write_text("".join(d.stdout for d in dumped))
    checked = cli("params", "--config", str(dump))
    assert checked.returncode == 0, checked.stderr
    launched.process.send_signal(signal.SIGINT)
    launched.wait_for("stopping", timeout=30)
    launched.process.send_signal(signal.SIGINT)  # the second Ctrl-C, while the stop is under way
    launched.process.send_signal(signal.SIGINT)
    assert launched.finish(timeout=90) == 0, launched.text
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"
    info = subprocess.run(["ros2", "bag", "info", str(bag)], capture_output=True, text=True, check=False, timeout=60)
    assert info.returncode == 0 and "/tractor/odom" in info.stdout


def test_launcher_plays_a_programme_with_only_its_bag_folder_and_says_what_ran(workdir):
    """--program follows no scenario: the one argument is the bag folder (it was taken for a
    scenario, "scenario file .../config/scenarios//tmp/.../bag.yaml not found")."""
    bag = workdir / "excitation" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--program", "steering", "--rtf", "5", "--duration", "8", str(bag)], ROOT)
    assert launched.finish(timeout=180) == 0, launched.text
    assert "excitation programme steering done" in launched.text and "n_shape done" not in launched.text
    assert "running excitation programme steering" in launched.text
    assert "blend too sharp" not in launched.text  # the straight scenario's start pose: no corners to warn of
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    assert json.loads((workdir / "report" / "metrics.json").read_text())["controller"] == "excitation"


def test_a_node_that_dies_stops_the_launcher_which_names_it_and_exits_non_zero(workdir):
    bag = workdir / "run" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--until-stopped", "straight", str(bag)], ROOT)
    launched.wait_for("starting", timeout=60)
    signal_the_controller(workdir, signal.SIGKILL)
    assert launched.finish(timeout=90) == 1, launched.text
    assert "controller_node exited with status" in launched.text
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir))


def test_a_refused_parameter_file_stops_the_launcher_before_anything_starts(workdir):
    params = workdir / "bad.yaml"
    params.write_text("controller_node:\n  ros__parameters:\n    control_rate: 0\n")
    result = subprocess.run(["bash", str(LAUNCHER), "straight", str(workdir / "bag")], cwd=ROOT, capture_output=True,
                            text=True, check=False, timeout=60, env={**os.environ, "TRACTOR_SIL_PARAMS": str(params)})
    assert result.returncode == 2
    assert f"{params}: controller_node: parameter 'control_rate'" in result.stderr
    assert not (workdir / "bag").exists()


def test_launch_file_at_5x_in_the_field_stops_by_itself_and_its_bag_replays_exactly(workdir):
    """With the controller and blends chosen on the command line, and a scenario that only a
    config folder other than the installed copy has (a new file, no colcon build)."""
    config = workdir / "config"
    shutil.copytree(ROOT / "config", config)
    shutil.copy(config / "scenarios" / "curve.yaml", config / "scenarios" / "my_curve.yaml")
    bag = workdir / "launch" / "bag"
    launched = Launched(["ros2", "launch", "tractor_sil", "sil.launch.py", "scenario:=my_curve", "rtf:=5",
                         "duration:=20", "realism:=field", "controller:=improved", "feasible_blends:=true",
                         f"bag:={bag}"], workdir, env={"TRACTOR_SIL_CONFIG_DIR": str(config)})
    assert launched.finish(timeout=180) == 0, launched.text
    assert "the run is done" in launched.text
    assert f"config folder {config}; scenario {config / 'scenarios' / 'my_curve.yaml'}" in launched.text
    # A clean self-stop: every node ends by itself with 0, no traceback.
    assert "Traceback" not in launched.text and "process has died" not in launched.text, launched.text
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir))
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    assert "scenario curve  controller improved  model dynamic" in report.stdout  # the name inside the file
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    assert metrics["feasible_blends"] is True
    assert metrics["measured_against"] == "ground_truth"
    # The field's localisation: noisy, 50 ms late (the bag's odometry lags the ground truth).
    assert metrics["sensed"]["path_error"]["rms"] != metrics["path_error"]["rms"]
    # The recorder has every command from the controller's first on (the controller subscribes
    # its odometry only once the recorder has its topics), so nothing the replay needs is missing.
    # (At 5x on a loaded machine the controller may fall behind its odometry queue and miss
    # some; what it answers, it answers once.)
    answers = metrics["command_answers"]
    assert answers["first_odometry_unanswered"] == 0 and answers["answered_twice"] == 0, answers
    replay = cli("replay", str(bag), "--tolerance", "1e-6")
    print(replay.stdout)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert int(replay.stdout.split("recomputed ")[1].split()[0]) > 900


def ros2(*args: str, timeout: float = 60) -> subprocess.CompletedProcess:
    """A ``ros2`` command against the running graph (without the daemon, which would outlive the test)."""
    return subprocess.run(["ros2", *args], capture_output=True, text=True, check=False, timeout=timeout)


def bag_messages(bag: Path, topic: str, msgtype: type) -> list:
    """The messages of one topic of a bag, read with the ROS install's rosbag2_py."""
    import rosbag2_py
    from rclpy.serialization import deserialize_message

    reader = rosbag2_py.SequentialReader()
    reader.open(rosbag2_py.StorageOptions(uri=str(bag), storage_id="mcap"), rosbag2_py.ConverterOptions("", ""))
    reader.set_filter(rosbag2_py.StorageFilter(topics=[topic]))
    messages = []
    while reader.has_next():
        _, data, _ = reader.read_next()
        messages.append(deserialize_message(data, msgtype))
    return messages


def wait_for_a_disengaged_command() -> None:
    """Disengaged: the controller answers odometry with zero commands, logged with engaged 0."""
    waiting = ros2("topic", "echo", "--once", "--no-daemon", "/tractor/controller/command_log",
                   "diagnostic_msgs/msg/DiagnosticArray", "--filter",
                   "any(v.key == 'engaged' and v.value == '0' for v in m.status[0].values)")
    assert waiting.returncode == 0, waiting.stderr


def test_engage_service_and_ros2_param_set_on_a_live_graph_and_its_bag_replays_exactly(workdir):
    """Started disengaged (zero commands, the reference held at the start), engaged with
    `ros2 service call`, retuned with `ros2 param set` (a refused change says why); the bag
    records both, and replay recomputes every command across them."""
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PoseStamped
    from std_msgs.msg import Bool

    from tractor_common.messages import command_record_from_msg, status_from_msg

    bag = workdir / "run" / "bag"
    # --disengaged: controller_node.engage_on_start false and planner_node.wait_for_engage true
    launched = Launched(["bash", str(LAUNCHER), "--until-stopped", "--disengaged", "straight", str(bag)], ROOT)
    launched.wait_for("starting", timeout=60)
    try:
        wait_for_a_disengaged_command()
        call = ros2("service", "call", "/tractor/controller/engage", "std_srvs/srv/SetBool", "{data: true}")
        assert call.returncode == 0 and "success=True" in call.stdout and "message='engaged'" in call.stdout, call.stdout + call.stderr
        launched.wait_for("/tractor/controller/engage: engaged", timeout=30)
        moving = ros2("topic", "echo", "--once", "--no-daemon", "/tractor/cmd/drive", "std_msgs/msg/Float64",
                      "--filter", "m.data > 0.2")
        assert moving.returncode == 0, moving.stderr
        refused = ros2("param", "set", "--no-daemon", "/controller_node", "controller", "improved")
        assert "parameter 'controller' cannot change while the controller runs" in refused.stdout + refused.stderr
        misspelt = ros2("param", "set", "--no-daemon", "/controller_node", "lateral_kpp", "1")
        assert "unknown parameter 'lateral_kpp'" in misspelt.stdout + misspelt.stderr, misspelt.stdout + misspelt.stderr
        assert "did you mean 'lateral_kp0'" in misspelt.stdout + misspelt.stderr
        changed = ros2("param", "set", "--no-daemon", "/controller_node", "distance_kp0", "1.5")
        assert changed.returncode == 0 and "successful" in changed.stdout, changed.stdout + changed.stderr
        launched.wait_for("parameters changed (revision 1)", timeout=30)
        retuned = ros2("topic", "echo", "--once", "--no-daemon", "/tractor/controller/status",
                       "diagnostic_msgs/msg/DiagnosticArray", "--filter",
                       "any(v.key == 'parameters_revision' for v in m.status[0].values)")
        assert retuned.returncode == 0, retuned.stderr
    finally:
        launched.process.send_signal(signal.SIGINT)
    assert launched.finish(timeout=90) == 0, launched.text
    assert not still_running(str(workdir))

    records = [command_record_from_msg(msg) for msg in bag_messages(bag, "/tractor/controller/command_log", DiagnosticArray)]
    first_engaged = next(i for i, r in enumerate(records) if r.engaged)
    assert first_engaged > 0 and all(r.command == (0.0, 0.0) for r in records[:first_engaged])
    assert all(r.engaged for r in records[first_engaged:])
    assert any(r.command.drive > 0.2 for r in records[first_engaged:])
    revised = [r for r in records if r.parameters_revision == 1]
    assert revised and all(r.parameters_revision == 1 for r in records[records.index(revised[0]):])
    assert [msg.data for msg in bag_messages(bag, "/tractor/engaged", Bool)] == [False, True]
    # The reference's clock starts at the engagement: until then it holds the start.
    engaged_at = records[first_engaged].receive_ns
    poses = [(msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec, msg.pose.position.x, msg.pose.position.y)
             for msg in bag_messages(bag, "/tractor/reference", PoseStamped)]
    held = {(x, y) for stamp, x, y in poses if stamp < engaged_at}
    assert held == {(0.0, 0.0)} and any((x, y) != (0.0, 0.0) for _, x, y in poses)
    # The retuned distance loop: Kp = Kp0 + 0.18 dKp, 0.42-0.78 before, 1.32-1.68 after.
    reports = [status_from_msg(msg) for msg in bag_messages(bag, "/tractor/controller/status", DiagnosticArray)]
    gains = [r.values for r in reports]
    assert max(v["distance_kp"] for v in gains if "distance_kp" in v and "parameters_revision" not in v) < 0.8
    # A status sent between the change and the next control step still shows the gains of the
    # step before it (the change takes effect at the next step): judge those after the first
    # command computed under the change.
    retuned = [r.values for r in reports if "parameters_revision" in r.values and r.stamp_ns > revised[0].receive_ns]
    assert retuned and min(v["distance_kp"] for v in retuned) > 1.3

    replay = cli("replay", str(bag), "--tolerance", "1e-9")
    print(replay.stdout)
    assert replay.returncode == 0, replay.stdout + replay.stderr
    assert int(replay.stdout.split("recomputed ")[1].split()[0]) >= len(records) - 2


CLEAN_STATUSES = "exit statuses: recorder 0, controller_node 0, planner_node 0, dynamics_node 0"


def test_self_stops_print_no_traceback_and_every_node_exits_0(workdir):
    """At a self-stop the nodes stop while their timers run: no node may fail ("publisher's
    context is invalid") and the launcher says how each ended. With the controller and blends
    chosen on the command line and a scenario from any path."""
    scenario = workdir / "scenarios" / "my_straight.yaml"
    scenario.parent.mkdir()
    shutil.copy(ROOT / "config" / "scenarios" / "straight.yaml", scenario)
    for run in range(3):
        bag = workdir / f"run{run}" / "bag"
        launched = Launched(["bash", str(LAUNCHER), "--rtf", "5", "--duration", "4", "--controller", "improved",
                             "--feasible-blends", str(scenario), str(bag)], ROOT)
        assert launched.finish(timeout=180) == 0, launched.text
        assert "my_straight.yaml done" in launched.text and CLEAN_STATUSES in launched.text, launched.text
        assert "Traceback" not in launched.text and "exited with failure" not in launched.text, launched.text
        assert (bag / "metadata.yaml").exists() and not still_running(str(workdir))
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    assert (metrics["scenario"], metrics["controller"], metrics["feasible_blends"]) == ("straight", "improved", True)


def test_a_launcher_whose_stdout_closed_still_stops_everything_and_closes_the_bag(workdir):
    """`launch_sil.sh ... | tee log` and Ctrl-C: tee ends with the same Ctrl-C, the launcher's
    next message meets a closed pipe. Here the reader closes the pipe, then SIGINT."""
    bag = workdir / "run" / "bag"
    process = subprocess.Popen(["bash", str(LAUNCHER), "--until-stopped", "straight", str(bag)], cwd=ROOT,
                               stdout=subprocess.PIPE, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL)
    assert process.stdout is not None
    seen, deadline = b"", time.monotonic() + 90
    while b"starting" not in seen and time.monotonic() < deadline and process.poll() is None:
        ready, _, _ = select.select([process.stdout], [], [], 1.0)
        if ready:
            chunk = os.read(process.stdout.fileno(), 65536)
            seen += chunk
            if not chunk:
                break
    assert b"starting" in seen, seen.decode(errors="replace")[-3000:]
    process.stdout.close()  # the reader is gone: every later write of the launcher meets EPIPE
    process.send_signal(signal.SIGINT)
    try:
        code = process.wait(timeout=120)
    except subprocess.TimeoutExpired:
        process.kill()
        pytest.fail("the launcher did not end after SIGINT with its stdout closed")
    assert code == 0  # not 141 (SIGPIPE) and no node that failed to stop
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"


def test_ctrl_c_right_after_the_start_stops_at_once_and_closes_the_bag(workdir):
    """A Ctrl-C while the nodes are still starting: none may miss it (a node that ignores it
    runs on until the launcher's SIGTERM, and the launcher then fails the run)."""
    bag = workdir / "run" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--until-stopped", "straight", str(bag)], ROOT)
    launched.wait_for("running straight", timeout=90)  # the nodes have just been started
    launched.process.send_signal(signal.SIGINT)
    assert launched.finish(timeout=120) == 0, launched.text
    assert "did not stop" not in launched.text and "exit statuses:" in launched.text, launched.text
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir))


def test_a_node_that_does_not_stop_fails_the_launcher_and_is_named(workdir):
    bag = workdir / "run" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--until-stopped", "straight", str(bag)], ROOT)
    launched.wait_for("starting", timeout=90)
    signal_the_controller(workdir, signal.SIGSTOP)  # hung: it will not answer SIGINT
    launched.process.send_signal(signal.SIGINT)
    assert launched.finish(timeout=120) == 1, launched.text
    assert "failed: controller_node did not stop within 10 s of SIGINT" in launched.text, launched.text
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir))


@pytest.mark.parametrize("arguments, message", [
    (["--rtf", "5", "--colour", "red"], "launch_sil.sh: unknown option --colour"),
    (["straight", "bag", "extra"], "launch_sil.sh: unexpected argument extra"),
    (["--controller", "best"], "--controller: parameter 'controller': expected one of"),
    (["--controller"], "launch_sil.sh: --controller needs a value"),
    (["--command-interface", "can"], "--command-interface: expected float64, ackermann, twist or isobus, got 'can'"),
    (["--realism", "feild"], "feild.yaml not found (did you mean field?)"),
])
def test_the_launcher_refuses_bad_arguments_in_one_line(workdir, arguments, message):
    result = subprocess.run(["bash", str(LAUNCHER), *arguments], cwd=workdir, capture_output=True, text=True,
                            check=False, timeout=120)
    assert result.returncode == 2 and message in result.stderr, result.stderr
    assert len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert not still_running(str(workdir))


@pytest.mark.parametrize("arguments, message", [
    (["controller:=improved", "colour:=red"], "sil.launch.py: unknown argument colour:=red"),
    (["controller:=best"], "sil.launch.py: argument controller: parameter 'controller': expected one of"),
    (["feasible_blends:=maybe"], "sil.launch.py: feasible_blends:=maybe: expected true or false"),
    (["scenario:=nowhere"], "sil.launch.py: unknown scenario 'nowhere'"),
    (["command_interface:=can"], "sil.launch.py: command_interface:=can: expected float64, ackermann, twist, isobus"),
    (["engage_on_start:=later"], "sil.launch.py: engage_on_start:=later: expected true or false"),
])
def test_the_launch_file_refuses_bad_arguments_in_one_line(workdir, arguments, message):
    result = subprocess.run(["ros2", "launch", "tractor_sil", "sil.launch.py", *arguments, "record:=false"],
                            cwd=workdir, capture_output=True, text=True, check=False, timeout=120)
    assert result.returncode == 2, result.stdout + result.stderr
    assert message in result.stderr and len(result.stderr.strip().splitlines()) == 1, result.stderr


def test_the_launch_file_starts_disengaged_with_engage_on_start_false(workdir):
    """engage_on_start:=false: the controller answers odometry with zero commands, logged as not
    engaged, until /tractor/controller/engage is called (the engagement itself: the launcher's test)."""
    launched = Launched(["ros2", "launch", "tractor_sil", "sil.launch.py", "scenario:=straight", "until_stopped:=true",
                         "record:=false", "engage_on_start:=false"], workdir)
    launched.wait_for("starting", timeout=90)
    try:
        wait_for_a_disengaged_command()
        engaged = ros2("param", "get", "/controller_node", "engage_on_start")
        assert "False" in engaged.stdout, engaged.stdout + engaged.stderr
        held = ros2("param", "get", "/planner_node", "wait_for_engage")
        assert "True" in held.stdout, held.stdout + held.stderr
    finally:
        launched.process.send_signal(signal.SIGINT)
        assert launched.finish(timeout=120) == 0, launched.text
    assert not still_running(str(workdir))


def test_the_launch_file_exits_non_zero_when_a_node_fails_while_it_stops(workdir):
    bag = workdir / "launch" / "bag"
    launched = Launched(["ros2", "launch", "tractor_sil", "sil.launch.py", "scenario:=straight", "until_stopped:=true",
                         f"bag:={bag}"], workdir)
    launched.wait_for("starting", timeout=90)
    signal_the_controller(workdir, signal.SIGSTOP, launched.process)  # hung: ros2 launch has to kill it
    launched.process.send_signal(signal.SIGINT)
    assert launched.finish(timeout=120) == 1, launched.text
    assert "controller_node-2 exited with status -9 while the launch stopped" in launched.text, launched.text
    assert (bag / "metadata.yaml").exists()
    assert not still_running(str(workdir))


@pytest.mark.skipif(subprocess.run(["ros2", "pkg", "prefix", "robot_localization"], capture_output=True,
                                   check=False).returncode != 0,
                    reason="robot_localization is not installed (the ROS 2 extras archive brings it)")
def test_robot_localization_in_the_loop_on_the_curve(workdir):
    """NavSatFix + Imu + wheel odometry fused by ekf_node and navsat_transform_node; the improved
    mode on /odometry/filtered under rtk reaches the goal, and the fused pose stays within 5 cm
    of the truth across the tractor after 10 s. The tracking targets (0.05 m max, 0.02 m RMS after 10 s) are met by
    the live graph (0.012 / 0.004 m on the curve at --rtf 2, load average 11 on 2 cores;
    docs/real_tractor.md), but a live figure depends on the machine's load: printed, and
    asserted only against a bound that a loop that does not track (an oscillating one was
    1.6 m off) cannot meet and load cannot break."""
    params = workdir / "improved.yaml"
    text = (ROOT / "config" / "tractor.yaml").read_text()
    params.write_text(text.replace('controller: "paper"', 'controller: "improved"')
                      .replace("feasible_blends: false", "feasible_blends: true"))
    bag = workdir / "rl" / "bag"
    launched = Launched(["env", f"TRACTOR_SIL_PARAMS={params}", "bash", str(LAUNCHER), "--rtf", "2", "--realism", "rtk",
                         "--localisation", "robot_localization", "curve", str(bag)], ROOT)
    code = launched.finish(timeout=400)
    assert code == 0 and "curve done" in launched.text, launched.text
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"
    info = subprocess.run(["ros2", "bag", "info", str(bag)], capture_output=True, text=True, check=False, timeout=60)
    for topic in ("/odometry/filtered", "/odometry/gps", "/tractor/gps/fix", "/tractor/imu/data", "/tf_static"):
        line = next(line for line in info.stdout.splitlines() if f"Topic: {topic} " in line)
        assert "Count: 0 " not in line, line
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    assert metrics["measured_against"] == "ground_truth" and metrics["reached_goal"] is True
    print(f"robot_localization, curve: path error after 10 s max {metrics['path_error']['max_after_10s']:.3f} m, "
          f"rms {metrics['path_error']['rms_after_10s']:.4f} m")
    assert metrics["path_error"]["max_after_10s"] < 0.5
    # The fused pose against the truth, read with rosbag2_py (the ROS Python has no rosbags).
    import math

    import rosbag2_py
    from nav_msgs.msg import Odometry
    from rclpy.serialization import deserialize_message

    reader = rosbag2_py.SequentialReader()
    reader.open(rosbag2_py.StorageOptions(uri=str(bag), storage_id="mcap"), rosbag2_py.ConverterOptions("cdr", "cdr"))
    reader.set_filter(rosbag2_py.StorageFilter(topics=["/odometry/filtered", "/tractor/ground_truth/odom"]))
    truth, fused = {}, []
    while reader.has_next():
        topic, data, _ = reader.read_next()
        message = deserialize_message(data, Odometry)
        stamp = message.header.stamp.sec * 10**9 + message.header.stamp.nanosec
        q = message.pose.pose.orientation
        pose = (message.pose.pose.position.x, message.pose.pose.position.y,
                math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z)))
        (fused.append((stamp, pose)) if topic == "/odometry/filtered" else truth.__setitem__(stamp, pose))
    stamps = sorted(truth)
    cross, along = [], []
    for stamp, (x, y, _) in fused:
        if stamp < 10 * 10**9:
            continue
        nearest = min(stamps[max(0, bisect.bisect_left(stamps, stamp) - 1):bisect.bisect_left(stamps, stamp) + 1],
                      key=lambda s: abs(s - stamp))
        if abs(nearest - stamp) <= 10**7:  # the truth of the same instant (100 Hz physics)
            tx, ty, yaw = truth[nearest]
            along.append(abs(math.cos(yaw) * (x - tx) + math.sin(yaw) * (y - ty)))
            cross.append(abs(-math.sin(yaw) * (x - tx) + math.cos(yaw) * (y - ty)))
    # Across the tractor is what the tracking sees (the along-track part is a time shift, up to
    # 5.2 cm measured: the RTK noise and the fix's 10 Hz passed through the ekf at 1 m/s).
    print(f"fused pose - truth after 10 s: cross-track max {max(cross, default=0):.3f} m, "
          f"along-track max {max(along, default=0):.3f} m")
    assert len(cross) > 1000 and max(cross) < 0.05, (len(cross), max(cross, default=None))
    # The controller's identity names its remapping: replay reads /odometry/filtered as it did.
    # Read from /tractor/odom the commands differed by 0.17 m/s and 0.54 rad/s. The recorder may
    # miss the ekf's first messages: replay names those commands apart, and the state they left
    # (the loops' integrals) is unknown, so the rest agree closely, not exactly: a few 1e-4 when
    # the recorder misses one or two, up to 0.017 rad/s seen when it missed ten. What this checks
    # is the topic: a tenth of the wrong topic's 0.54 rad/s.
    replay = cli("replay", str(bag), "--tolerance", "1e-9")
    assert int(replay.stdout.split("recomputed ")[1].split()[0]) > 1000, replay.stdout + replay.stderr
    drive, steer = (float(x) for x in re.search(r"largest difference drive ([\d.e-]+) m/s, steer ([\d.e-]+) rad/s",
                                                 replay.stdout).groups())
    assert drive < 0.017 and steer < 0.054, replay.stdout
    assert metrics["sensed_topic"] == "/odometry/filtered"


def test_the_graph_over_isobus_follows_the_curve_to_its_goal(workdir):
    """`--command-interface isobus`: the controller's steering reaches the dynamics node's
    simulated steering ECU through guidance_bridge_node and a CAN bus between the processes
    (udp_multicast, interface-local); the joints are the ECU's machine info at 10 Hz. The live
    figures are printed (Float64 through the same live graph at --rtf 2 read 0.386 / 0.084 m,
    ISOBUS 0.381 / 0.083 m, on a loaded machine); the bound asserted is one a tractor that
    does not steer cannot meet and load cannot break."""
    bag = workdir / "isobus" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--rtf", "2", "--command-interface", "isobus", "curve", str(bag)], ROOT)
    code = launched.finish(timeout=400)
    assert code == 0 and "curve done" in launched.text, launched.text
    assert "guidance_bridge_node 0" in launched.text and "simulated steering ECU on udp_multicast" in launched.text
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    print(f"isobus, curve (live): path error after 10 s max {metrics['path_error']['max_after_10s']:.3f} m, "
          f"rms {metrics['path_error']['rms_after_10s']:.4f} m")
    assert metrics["reached_goal"] is True and metrics["path_error"]["max_after_10s"] < 1.0
    counts, sim = metrics["message_counts"], metrics["sim_time_s"]
    assert counts["/tractor/joint_states"] / sim == pytest.approx(10.0, rel=0.05)  # the machine info, not the plant's 50 Hz
    assert counts["/tractor/odom"] / sim == pytest.approx(50.0, rel=0.03)


@pytest.mark.parametrize("interface", ["ackermann", "twist"])
def test_the_graph_of_a_servo_tractor_under_a_drivers_interface_follows_the_curve_to_its_goal(workdir, interface):
    """`--command-interface ackermann|twist --realism servo`: the controller sends the driver's
    topic and the dynamics node's steering ECU follows it through its angle servo (0.1 s, 0.13 s,
    30 deg/s). The graph starts (the controller waits for the tractor on the driver's topic, not
    on /tractor/cmd/steer, which this tractor does not subscribe) and reaches the goal; the live
    figures are printed (ackermann and twist at --rtf 2 read 0.006 / 0.003 m)."""
    bag = workdir / interface / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--rtf", "2", "--command-interface", interface, "--realism", "servo",
                         "--controller", "improved", "--feasible-blends", "curve", str(bag)], ROOT)
    code = launched.finish(timeout=400)
    assert code == 0 and "curve done" in launched.text, launched.text
    assert not still_running(str(workdir)), "a node or the recorder outlived the launcher"
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode == 0, report.stderr
    metrics = json.loads((workdir / "report" / "metrics.json").read_text())
    print(f"{interface}, servo, curve (live): path error after 10 s max {metrics['path_error']['max_after_10s']:.3f} m, "
          f"rms {metrics['path_error']['rms_after_10s']:.4f} m")
    assert metrics["realism"] == "servo" and metrics["reached_goal"] is True
    assert metrics["path_error"]["max_after_10s"] < 0.1


def test_an_unknown_localisation_is_refused_before_anything_starts(workdir):
    result = subprocess.run(["bash", str(LAUNCHER), "--localisation", "gps_only", "curve", str(workdir / "bag")],
                            cwd=ROOT, capture_output=True, text=True, check=False, timeout=60)
    assert result.returncode == 2
    assert "--localisation: expected direct or robot_localization, got 'gps_only'" in result.stderr
    assert not (workdir / "bag").exists()


def test_a_planned_field_on_the_live_graph_starts_with_the_clock_and_tracks_as_in_the_runner(workdir):
    """A field's plan (K-turns) on the live graph: the planner builds its timed path and its
    planned path before the clock starts, so the first reference is stamped at the clock's start
    and the figures are the runner's for the same plan and seed (once 5.77 m and a turn of
    18.7 m, reversing at 2.71 m/s for a plan's 1 m/s, with the first reference 5 s late)."""
    from geometry_msgs.msg import PoseStamped

    plan = workdir / "plan"
    planned = cli("plan", str(ROOT / "config/fields/rectangle.yaml"), "--out", str(plan), "--width", "3",
                  "--allow-reverse", "--headland", "7", "--no-plot")
    assert planned.returncode == 0, planned.stderr
    scenario = plan / "scenario.yaml"
    runner = cli("run", "--scenario", str(scenario), "--controller", "improved", "--realism", "rtk", "--duration", "80",
                 "--no-plots", "--no-bag", "--out", str(workdir / "runner"), "--quiet")
    assert runner.returncode in (0, 1), runner.stderr
    bag = workdir / "live" / "bag"
    launched = Launched(["bash", str(LAUNCHER), "--rtf", "2", "--duration", "80", "--realism", "rtk", "--controller",
                         "improved", str(scenario), str(bag)], ROOT)
    assert launched.finish(timeout=400) == 0, launched.text
    stamps = [m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in bag_messages(bag, "/tractor/reference", PoseStamped)]
    assert stamps[0] <= 0.02, stamps[:5]  # within one control period of the clock's start
    report = cli("report", str(bag), "--out", str(workdir / "report"))
    assert report.returncode in (0, 1), report.stderr
    live = json.loads((workdir / "report" / "metrics.json").read_text())
    sim = json.loads((workdir / "runner" / "metrics.json").read_text())
    print(f"field plan, 80 s: path max live {live['path_error']['max']:.4f} m, runner {sim['path_error']['max']:.4f} m; "
          f"turns live {live['field']['turn_path_error_max']}, runner {sim['field']['turn_path_error_max']}")
    for key in ("max", "rms"):
        assert live["path_error"][key] <= max(1.1 * sim["path_error"][key], sim["path_error"][key] + 0.005), key
    reversing = [t for t in live["field"]["turns"] if t.get("reverse_speed_max") is not None]
    assert all(t["reverse_speed_max"] <= 1.1 for t in reversing)  # the plan's reverse speed: its turn speed, 1 m/s
