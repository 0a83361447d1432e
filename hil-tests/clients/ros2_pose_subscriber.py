"""An independent ROS 2 peer for `tsloc solve --ros2` and `tsloc localize --ros2`: Eclipse
Cyclone DDS (the `cyclonedds` package from the Python registry, the DDS that ROS 2's
rmw_cyclonedds runs on) subscribes on loopback *after* tsloc has published, as a late ROS 2
node would, with ROS 2's type and topic names and QoS, and checks the pose, the covariance
order, the frame ids, the stamp, /tf_static and the diagnostics against tsloc's own JSON result,
and the node `tsloc` on ROS 2's graph (`ros_discovery_info`) with the writers DDS discovered.

    python ros2_pose_subscriber.py solve TSLOC_BINARY PROBLEM.json
    python ros2_pose_subscriber.py localize TSLOC_BINARY SITE.toml   (starts `tsloc sim site`)
    python ros2_pose_subscriber.py odom TSLOC_BINARY PROBLEM.json     (map -> odom on /tf)
    python ros2_pose_subscriber.py odom-owned TSLOC_BINARY PROBLEM.json (another localiser owns it)
    python ros2_pose_subscriber.py monitor TSLOC_BINARY SITE.toml      (`tsloc monitor --ros2`
        against `tsloc sim site`: the watch on /diagnostics, a 3 mm slip, the arm stopped)
    python ros2_pose_subscriber.py tracking TSLOC_BINARY SITE.toml     (`tsloc localize
        --tracking --ros2` in real time: the pose refined during the sweep, then its result)
    python ros2_pose_subscriber.py solve TSLOC_BINARY PROBLEM.json --fastdds FASTDDS_SUBSCRIBER
        (the same checks on what a plain Fast DDS subscriber, limited to 127.0.0.1, received)
"""

import json
import queue
import tempfile
import threading
import math
import os
import subprocess
import sys
import time
from dataclasses import dataclass

# Loopback only. Run inside a network namespace whose lo has multicast on (`.ci/run` makes
# one): RustDDS discovers over multicast there; with unicast discovery alone on a plain lo it
# does not find Cyclone's readers (their only locators are loopback ones).
os.environ.setdefault(
    "CYCLONEDDS_URI",
    "<CycloneDDS><Domain><General><Interfaces><NetworkInterface name=\"lo\" multicast=\"true\"/>"
    "</Interfaces><AllowMulticast>true</AllowMulticast></General></Domain></CycloneDDS>",
)

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl.types import array, float64, int32, sequence, uint8, uint32  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


# The ROS 2 messages as rosidl maps them to IDL (common_interfaces), with rmw's DDS names.
@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: int32
    nanosec: uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: float64
    y: float64
    z: float64
    w: float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseWithCovariance(IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovariance_"):
    pose: Pose
    covariance: array[float64, 36]


@dataclass
class PoseWithCovarianceStamped(
    IdlStruct, typename="geometry_msgs::msg::dds_::PoseWithCovarianceStamped_"
):
    header: Header
    pose: PoseWithCovariance


@dataclass
class Vector3(IdlStruct, typename="geometry_msgs::msg::dds_::Vector3_"):
    x: float64
    y: float64
    z: float64


@dataclass
class Transform(IdlStruct, typename="geometry_msgs::msg::dds_::Transform_"):
    translation: Vector3
    rotation: Quaternion


@dataclass
class TransformStamped(IdlStruct, typename="geometry_msgs::msg::dds_::TransformStamped_"):
    header: Header
    child_frame_id: str
    transform: Transform


@dataclass
class TFMessage(IdlStruct, typename="tf2_msgs::msg::dds_::TFMessage_"):
    transforms: sequence[TransformStamped]


@dataclass
class KeyValue(IdlStruct, typename="diagnostic_msgs::msg::dds_::KeyValue_"):
    key: str
    value: str


@dataclass
class DiagnosticStatus(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticStatus_"):
    level: uint8
    name: str
    message: str
    hardware_id: str
    values: sequence[KeyValue]


@dataclass
class DiagnosticArray(IdlStruct, typename="diagnostic_msgs::msg::dds_::DiagnosticArray_"):
    header: Header
    status: sequence[DiagnosticStatus]


# rmw_dds_common's graph message, Iron-or-later layout (16-byte Gid), on `ros_discovery_info`.
@dataclass
class Gid(IdlStruct, typename="rmw_dds_common::msg::dds_::Gid_"):
    data: array[uint8, 16]


@dataclass
class NodeEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::NodeEntitiesInfo_"):
    node_namespace: str
    node_name: str
    reader_gid_seq: sequence[Gid]
    writer_gid_seq: sequence[Gid]


@dataclass
class ParticipantEntitiesInfo(IdlStruct, typename="rmw_dds_common::msg::dds_::ParticipantEntitiesInfo_"):
    gid: Gid
    node_entities_info_seq: sequence[NodeEntitiesInfo]


def graph_check(dp, latched, namespace, topics):
    """ROS 2's graph knows tsloc's node from `ros_discovery_info`: its participant's GUID, the
    node `tsloc` in `namespace`, and as its writers the GUIDs that DDS discovery (Cyclone's
    DCPSPublication) gives the writers of `topics`."""
    graph = DataReader(dp, Topic(dp, "ros_discovery_info", ParticipantEntitiesInfo), latched)
    publications = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)
    deadline = time.time() + 20
    writers = {}
    while time.time() < deadline and not set(topics) <= set(writers):
        for p in publications.take(N=100):
            writers[p.topic_name] = (p.key.bytes, p.participant_key.bytes)
        time.sleep(0.05)
    check(set(topics) <= set(writers), f"writers discovered: {sorted(writers)}")
    info = take_one(graph, "ros_discovery_info (transient local)")[-1]
    participant = writers[topics[0]][1]
    check(bytes(info.gid.data) == participant, "the graph's participant GUID is the writers' participant")
    nodes = [(n.node_namespace, n.node_name) for n in info.node_entities_info_seq]
    check(nodes == [(namespace, "tsloc")], f"nodes {nodes}")
    listed = {bytes(g.data) for g in info.node_entities_info_seq[0].writer_gid_seq}
    for topic in topics:
        check(writers[topic][0] in listed, f"the writer of {topic} is not the node's")


def fail(message):
    print(f"ros2 peer: FAIL: {message}")
    sys.exit(1)


def check(condition, message):
    if not condition:
        fail(message)


def take_one(reader, what, timeout=20.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        samples = reader.take(N=10)
        if samples:
            return samples
        time.sleep(0.05)
    fail(f"no {what} within {timeout} s")


def rotation_from_quaternion(q):
    x, y, z, w = q.x, q.y, q.z, q.w
    return [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]


def rotation_from_rpy(roll, pitch, yaw):
    """nalgebra's from_euler_angles: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return [
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ]


def start_sim_site(tsloc, directory, time_scale="50"):
    """`tsloc sim site` on free ports (its stdin a pipe for commands); returns (process,
    station link, rtde, primary)."""
    link = os.path.join(directory, "station")
    sim = subprocess.Popen(
        [tsloc, "sim", "site", "--rtde-port", "0", "--primary-port", "0", "--json",
         "--time-scale", time_scale, "--link", link],
        stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    sim.stdout.readline()  # the pty
    ready = json.loads(sim.stdout.readline())
    port = lambda key: ready["listening"][key].rsplit(":", 1)[1]
    return sim, link, port("rtde"), port("primary")


def device_args(link, rtde, primary):
    """tsloc's options for the devices of a `tsloc sim site`."""
    return ["--station-port", link, "--rtde-port", rtde, "--primary-port", primary]


def ros_args(domain, linger):
    """tsloc's --ros2 options: `domain`, the namespace /robot1, loopback only, `linger` s."""
    return ["--ros2", "--ros-domain", str(domain), "--ros-namespace", "/robot1",
            "--ros-linger", str(linger), "--ros-interface", "127.0.0.1"]


def compose(a, b):
    """(R, t) of a ∘ b."""
    (ra, ta), (rb, tb) = a, b
    r = [[sum(ra[i][k] * rb[k][j] for k in range(3)) for j in range(3)] for i in range(3)]
    t = [sum(ra[i][k] * tb[k] for k in range(3)) + ta[i] for i in range(3)]
    return r, t


def transform_rt(tr):
    return rotation_from_quaternion(tr.rotation), [tr.translation.x, tr.translation.y, tr.translation.z]


def odom_check(tsloc, problem, owned):
    """The robot's odometry (odom -> base_link) goes out on /tf first; tsloc must publish
    map -> odom with map -> odom -> base_link equal to its pose, or, while another localiser
    publishes map -> odom, not at all."""
    domain = 58
    dp = DomainParticipant(domain)
    tf_qos = Qos(Policy.Reliability.Reliable(max_blocking_time=1), Policy.Durability.Volatile,
                 Policy.History.KeepLast(100))
    tf_topic = Topic(dp, "rt/tf", TFMessage)
    tf_writer = DataWriter(dp, tf_topic, tf_qos)
    tf_reader = DataReader(dp, tf_topic, tf_qos)
    yaw = 0.3
    odom_base = Transform(Vector3(1.0, 2.0, 0.0),
                          Quaternion(0.0, 0.0, math.sin(yaw / 2), math.cos(yaw / 2)))
    other = Transform(Vector3(100.0, 0.0, 0.0), Quaternion(0.0, 0.0, 0.0, 1.0))
    stop = threading.Event()

    def odometry():
        while not stop.is_set():
            now = time.time()
            stamp = Time(int(now), int((now % 1) * 1e9))
            transforms = [TransformStamped(Header(stamp, "odom"), "base_link", odom_base)]
            if owned:
                transforms.append(TransformStamped(Header(stamp, "map"), "odom", other))
            tf_writer.write(TFMessage(transforms))
            time.sleep(0.05)

    thread = threading.Thread(target=odometry, daemon=True)
    thread.start()
    time.sleep(1.0)
    proc = subprocess.Popen(
        [tsloc, "solve", problem, "--ros2", "--ros-domain", str(domain), "--ros-linger", "4",
         "--ros-interface", "127.0.0.1", "--ros-odom-frame", "odom"],
        stdout=subprocess.PIPE, text=True)
    try:
        result = json.loads(proc.stdout.readline())
        map_base = (result["rotation"], result["translation"])
        latched = Qos(Policy.Reliability.Reliable(max_blocking_time=1),
                      Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
        diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), latched)
        values = {kv.key: kv.value for kv in take_one(diagnostics, "diagnostics")[0].status[0].values}
        verdict = values.get("map_to_odom", "")
        corrections = []
        deadline = time.time() + 8
        while time.time() < deadline and len(corrections) < 5:
            for msg in tf_reader.take(N=100):
                for t in msg.transforms:
                    if (t.header.frame_id, t.child_frame_id) == ("map", "odom") and \
                            abs(t.transform.translation.x - 100.0) > 1e-9:
                        corrections.append(t)
            time.sleep(0.05)
        if owned:
            check(verdict.startswith("not published: another localiser"), f"map_to_odom: {verdict!r}")
            check(not corrections, f"tsloc published map -> odom although another localiser owns it: {corrections[:1]}")
            print("ros2 peer (odom-owned): no map -> odom from tsloc while another localiser publishes it")
            return
        check(verdict == "published" or verdict.startswith("waiting"), f"map_to_odom: {verdict!r}")
        check(len(corrections) >= 5, f"map -> odom: {len(corrections)} messages in 8 s (republished at 10 Hz)")
        r, t = compose(transform_rt(corrections[-1].transform), transform_rt(odom_base))
        worst = max(max(abs(r[i][j] - map_base[0][i][j]) for i in range(3) for j in range(3)),
                    max(abs(t[i] - map_base[1][i]) for i in range(3)))
        check(worst < 1e-9, f"map -> odom -> base_link is off tsloc's pose by {worst}")
        stamps = [c.header.stamp.sec + c.header.stamp.nanosec * 1e-9 for c in corrections]
        check(all(b >= a for a, b in zip(stamps, stamps[1:])), "stamps advance")
        print(f"ros2 peer (odom): {len(corrections)} map -> odom on /tf, map -> odom -> base_link "
              f"equal to tsloc's pose within {worst:.1e}")
    finally:
        stop.set()
        proc.kill()
        proc.wait()


def monitor_check(tsloc, site_file):
    """`tsloc monitor --ros2` against `tsloc sim site`: the watch's status `tsloc/robot1:
    monitor` on /diagnostics beside the localisation's (OK while the base stays), then a 3 mm
    slip across the line of sight: the status turns ERROR with the figures of tsloc's own
    `base-shift` line, and at the end says the arm was stopped."""
    domain = 59
    directory = tempfile.mkdtemp(prefix="tsloc-ros2-monitor-")
    log = tempfile.TemporaryFile(mode="w+")
    sim, link, rtde, primary = start_sim_site(tsloc, directory, "20")
    with open(site_file) as f:
        text = f.read()
    stopping = os.path.join(directory, "site.toml")
    with open(stopping, "w") as f:
        f.write(text + '\n[monitor]\non_shift = "stop"\n')
    dp = DomainParticipant(domain)
    # Joined before tsloc starts, keeping what comes (tsloc's writer keeps its last message
    # only: one written right after another may replace it before it is sent).
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=1),
              Policy.Durability.TransientLocal, Policy.History.KeepLast(64))
    diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), qos)
    proc = subprocess.Popen(
        [tsloc, "monitor", "--config", stopping, "--json", "--duration-s", "120",
         "--journal", os.path.join(directory, "monitor.jsonl"),
         *device_args(link, rtde, primary), *ros_args(domain, 3)],
        stdout=subprocess.PIPE, stderr=log, text=True)
    lines = stdout_lines(proc)
    pending = []

    def monitor_statuses(timeout, want):
        """The next diagnostics whose monitor status satisfies `want`, in the order they came
        (those after it kept for the next call); (message, the statuses by name)."""
        deadline = time.time() + timeout
        while time.time() < deadline:
            pending.extend(m for m in diagnostics.take(N=100) if isinstance(m, DiagnosticArray))
            while pending:
                msg = pending.pop(0)
                by_name = {st.name: st for st in msg.status}
                st = by_name.get("tsloc/robot1: monitor")
                if st is not None and want(st):
                    return msg, by_name
            time.sleep(0.02)
        log.seek(0)
        fail(f"no monitor status as wanted within {timeout} s; tsloc said: {log.read()[-1500:]}")

    def values(st):
        return {kv.key: kv.value for kv in st.values}

    try:
        localized = json.loads(next_line(lines, 120, "localisation", log))
        check(localized.get("event") == "localized", f"first line {localized}")
        check(localized["registration"]["gate"]["passed"], "the localisation passed its gate")
        # Watching: OK, every second, beside the localisation's status.
        msg, by_name = monitor_statuses(
            60, lambda st: st.level == 0 and int(values(st)["measurements"]) >= 100)
        check("tsloc/robot1: localisation" in by_name,
              f"the localisation's status beside the monitor's: {list(by_name)}")
        check(by_name["tsloc/robot1: localisation"].level == 0, "the localisation passed")
        check(msg.header.frame_id == "map", f"frame {msg.header.frame_id!r}")
        watching = values(by_name["tsloc/robot1: monitor"])
        check(watching["base_shifts"] == "0" and watching["on_shift"] == "stop", f"{watching}")
        # The base slips 3 mm across the line of sight.
        sim.stdin.write("status\n")
        sim.stdin.flush()
        status = json.loads(sim.stdout.readline())["status"]  # the sim answers at once
        (px, py), (sx, sy) = status["prism_site_m"][:2], status["station_site_m"][:2]
        norm = math.hypot(px - sx, py - sy)
        sim.stdin.write(f"shift {-(py - sy) / norm * 3.0} {(px - sx) / norm * 3.0}\n")
        sim.stdin.flush()
        shift = json.loads(next_line(lines, 60, "base-shift line", log))
        check(shift.get("event") == "base-shift", f"{shift}")
        _, by_name = monitor_statuses(30, lambda st: st.level == 2)
        got = values(by_name["tsloc/robot1: monitor"])
        check(abs(float(got["shift_mm"]) - shift["shift_mm"]) < 1e-3,
              f"shift {got['shift_mm']} mm against tsloc's {shift['shift_mm']}")
        check(int(got["device_ms"]) == shift["device_ms"], f"device_ms {got['device_ms']}")
        check(got["base_shifts"] == "1", f"{got}")
        ended = json.loads(next_line(lines, 60, "ended line", log))
        check(ended.get("event") == "ended", f"{ended}")
        if "ended" in got:
            # The end came right after the shift and replaced it in tsloc's writer.
            final = got
        else:
            _, by_name = monitor_statuses(10, lambda st: "ended" in values(st))
            final = values(by_name["tsloc/robot1: monitor"])
        check(by_name["tsloc/robot1: monitor"].level == 2 and final["ended"] == "arm-stopped",
              f"{final}")
        check(abs(float(final["shift_mm"]) - shift["shift_mm"]) < 1e-3, f"{final}")
        check(int(final["measurements"]) == ended["monitor"]["samples"], f"{final}")
        code = proc.wait(timeout=30)
        check(code == 4, f"tsloc monitor exited {code}, not 4 (a base shift)")
        print(f"ros2 peer (monitor): the watch on /diagnostics (OK at {watching['measurements']} "
              f"measurements), a 3 mm slip as ERROR with tsloc's figures ({shift['shift_mm']:.2f} mm, "
              f"1σ {shift['sigma_mm']:.2f}, over {shift['samples']} samples), the arm stopped at "
              f"the end, exit 4")
    finally:
        proc.kill()
        proc.wait()
        sim.kill()
        sim.wait()


def tracking_check(tsloc, site_file):
    """`tsloc localize --tracking --ros2` against `tsloc sim site` in real time, this peer
    subscribed before it starts: the pose refined after the sweep's second line goes out on
    tsloc/pose_refining with its own gate (the status `refining` on /diagnostics), never on the
    result's topic, which carries the sweep's result alone, equal to tsloc's JSON."""
    domain = 60
    directory = tempfile.mkdtemp(prefix="tsloc-ros2-tracking-")
    sim, link, rtde, primary = start_sim_site(tsloc, directory, "1")
    dp = DomainParticipant(domain)
    qos = Qos(Policy.Reliability.Reliable(max_blocking_time=1),
              Policy.Durability.TransientLocal, Policy.History.KeepLast(16))
    volatile = Qos(Policy.Reliability.Reliable(max_blocking_time=1),
                   Policy.Durability.Volatile, Policy.History.KeepLast(16))
    poses = DataReader(dp, Topic(dp, "rt/robot1/tsloc/pose", PoseWithCovarianceStamped), qos)
    refining = DataReader(
        dp, Topic(dp, "rt/robot1/tsloc/pose_refining", PoseWithCovarianceStamped), volatile)
    diagnostics = DataReader(dp, Topic(dp, "rt/diagnostics", DiagnosticArray), qos)
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(
        [tsloc, "localize", "--config", site_file, "--tracking", "--json",
         "--journal", os.path.join(directory, "journal.jsonl"),
         *device_args(link, rtde, primary), *ros_args(domain, 5)],
        stdout=subprocess.PIPE, stderr=log, text=True)
    lines = stdout_lines(proc)
    try:
        got_poses, got_refined, statuses = [], [], {}
        result = json.loads(next_line(lines, 180, "tsloc's result", log))
        check(result["gate"]["passed"], f"the sweep did not pass its gate: {result}")
        t = result["pose_station_from_base"]["translation_m"]

        def is_result(p):
            q = p.pose.pose.position
            return max(abs(q.x - t[0]), abs(q.y - t[1]), abs(q.z - t[2])) < 1e-12

        # The result's diagnostics go out before its pose: wait for both.
        deadline = time.time() + 5
        while time.time() < deadline:
            got_poses.extend(m for m in poses.take(N=16) if isinstance(m, PoseWithCovarianceStamped))
            got_refined.extend(
                m for m in refining.take(N=16) if isinstance(m, PoseWithCovarianceStamped))
            for m in diagnostics.take(N=16):
                if isinstance(m, DiagnosticArray):
                    for st in m.status:
                        statuses.setdefault(st.name, []).append(
                            (st.level, {kv.key: kv.value for kv in st.values}))
            if statuses.get("tsloc/robot1: localisation") and got_poses and is_result(got_poses[-1]):
                break
            time.sleep(0.05)
        refined = [v for _, v in statuses.get("tsloc/robot1: refining", [])]
        check(len(refined) >= 1 and refined[-1].get("refining") == "line 2 of 3",
              f"the refined pose's status: {refined}")
        final = [v for _, v in statuses.get("tsloc/robot1: localisation", [])]
        check(final and final[-1].get("gate_passed") == "true" and "refining" not in final[-1],
              f"the result's status: {final}")
        check(len(got_poses) == 1 and is_result(got_poses[0]),
              f"the result's topic carries the result alone: {len(got_poses)} pose(s)")
        passed = refined[-1]["gate_passed"] == "true"
        check(len(got_refined) == (1 if passed else 0),
              f"{len(got_refined)} refined pose(s) (its gate {refined[-1]['gate_passed']})")
        apart = None
        if passed:
            first, last = got_refined[0].pose.pose.position, got_poses[0].pose.pose.position
            apart = math.dist((first.x, first.y, first.z), (last.x, last.y, last.z)) * 1e3
            sigma = math.sqrt(sum(got_refined[0].pose.covariance[7 * i] for i in range(3))) * 1e3
            check(0 < apart < 5 * sigma + 2,
                  f"the refined pose {apart:.2f} mm from the result, its 1σ {sigma:.2f} mm")
        print(f"ros2 peer (tracking): the pose refined after line 2 of 3 on tsloc/pose_refining "
              f"(gate {refined[-1]['gate_passed']}"
              f"{'' if apart is None else f', {apart:.2f} mm from the result'}), the result alone "
              f"on tsloc/pose, equal to tsloc's JSON")
    finally:
        proc.kill()
        proc.wait()
        sim.kill()
        sim.wait()


def stdout_lines(proc):
    """A queue of the process's stdout lines, read by a thread (so that a wait has a deadline)."""
    lines = queue.Queue()

    def pump():
        for line in proc.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=pump, daemon=True).start()
    return lines


def next_line(lines, timeout, what, log):
    """The next stdout line within `timeout` s, or a failure saying what was awaited."""
    try:
        line = lines.get(timeout=timeout)
    except queue.Empty:
        line = None
    if line is None:
        log.seek(0)
        fail(f"no {what} on tsloc's stdout within {timeout} s: {log.read()[-1500:]}")
    return line


def fastdds_receive(binary, domain, topics, timeout=20.0):
    """One sample of each (topic, IDL type) through the Fast DDS late subscriber `binary`,
    decoded with the type's IDL (the CDR bytes as Fast DDS received them)."""
    names = [f"{name}={kind.__idl_typename__.replace('.', '::')}" for name, kind in topics]
    run = subprocess.run([binary, str(domain), str(timeout)] + names,
                         capture_output=True, text=True, timeout=timeout + 30)
    got = {}
    kinds = dict(topics)
    for line in run.stdout.splitlines():
        # Fast DDS may log to stdout too: only `<topic> <hex>` lines are samples.
        name, _, payload = line.partition(" ")
        if name in kinds and name not in got:
            got[name] = bytes.fromhex(payload)
    check(run.returncode == 0 and len(got) == len(topics),
          f"Fast DDS received {sorted(got)}: {run.stderr.strip()[-2000:]}")
    return {name: kinds[name].deserialize(data) for name, data in got.items()}


def main():
    mode, tsloc, input_file = sys.argv[1], sys.argv[2], sys.argv[3]
    # --fastdds BINARY: receive with the Fast DDS late subscriber instead of Cyclone.
    fastdds = sys.argv[sys.argv.index("--fastdds") + 1] if "--fastdds" in sys.argv else None
    if mode in ("odom", "odom-owned"):
        odom_check(tsloc, input_file, mode == "odom-owned")
        return
    if mode == "monitor":
        monitor_check(tsloc, input_file)
        return
    if mode == "tracking":
        tracking_check(tsloc, input_file)
        return
    domain = 57
    ros = ros_args(domain, 30)
    started = time.time()
    helpers = []
    if mode == "solve":
        command = [tsloc, "solve", input_file] + ros
    elif mode == "localize":
        directory = tempfile.mkdtemp(prefix="tsloc-ros2-")
        sim, link, rtde, primary = start_sim_site(tsloc, directory)
        helpers.append(sim)
        command = [tsloc, "localize", "--config", input_file, "--json",
                   "--journal", os.path.join(directory, "journal.jsonl"),
                   *device_args(link, rtde, primary)] + ros
    else:
        fail(f"mode {mode!r}: solve or localize")
    log = tempfile.TemporaryFile(mode="w+")
    proc = subprocess.Popen(command, stdout=subprocess.PIPE, stderr=log, text=True)
    try:
        line = proc.stdout.readline()
        if not line:
            log.seek(0)
            fail(f"tsloc printed no result: {log.read()[-2000:]}")
        result = json.loads(line)
        if mode == "solve":
            check(result["ok"], f"tsloc solve failed: {result}")
            t, rotation, covariance = result["translation"], result["rotation"], result["covariance"]
            chi2, dof, targets = result["chi2"], result["dof"], len(result["targets"])
            sigmas = None
        else:
            check(result["gate"]["passed"], f"tsloc localize did not pass its gate: {result}")
            p = result["pose_station_from_base"]
            t, rotation, covariance = p["translation_m"], rotation_from_rpy(*p["rotation_rpy_rad"]), None
            sigmas = [s * 1e-3 for s in p["sigma_translation_mm"]] + [s * 1e-3 for s in p["sigma_rotation_mrad"]]
            chi2, dof, targets = result["chi2"]["value"], result["chi2"]["dof"], len(result["targets"])
        # tsloc has published; this node joins only now.
        time.sleep(0.5)
        topics = [("rt/robot1/tsloc/pose", PoseWithCovarianceStamped),
                  ("rt/tf_static", TFMessage), ("rt/diagnostics", DiagnosticArray)]
        if fastdds:
            received = fastdds_receive(fastdds, domain, topics)
            pose, tf, d = (received[name] for name, _ in topics)
            peer = "Fast DDS (UDPv4 on 127.0.0.1 only, as ROS_LOCALHOST_ONLY=1)"
        else:
            dp = DomainParticipant(domain)
            latched = Qos(Policy.Reliability.Reliable(max_blocking_time=1),
                          Policy.Durability.TransientLocal, Policy.History.KeepLast(1))
            readers = [DataReader(dp, Topic(dp, name, kind), latched) for name, kind in topics]
            poses = take_one(readers[0], "pose (transient local, late subscriber)")
            check(len(poses) == 1, f"depth 1: one pose kept, got {len(poses)}")
            pose = poses[0]
            tf = take_one(readers[1], "/tf_static (transient local)")[0]
            d = take_one(readers[2], "diagnostics")[0]
            peer = "Cyclone DDS"
        msg = pose
        check(msg.header.frame_id == "map", f"frame_id {msg.header.frame_id!r}")
        stamp = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        check(started - 1 <= stamp <= time.time() + 1, f"stamp {stamp} not the measurement's time")
        position = msg.pose.pose.position
        check(max(abs(position.x - t[0]), abs(position.y - t[1]), abs(position.z - t[2])) < 1e-12,
              f"position {position} vs {t}")
        r = rotation_from_quaternion(msg.pose.pose.orientation)
        worst = max(abs(r[i][j] - rotation[i][j]) for i in range(3) for j in range(3))
        check(worst < 1e-12, f"rotation off by {worst}")
        q = msg.pose.pose.orientation
        check(abs(math.sqrt(q.x**2 + q.y**2 + q.z**2 + q.w**2) - 1) < 1e-12, "unit quaternion")
        c = msg.pose.covariance
        if covariance is not None:
            # ROS's order (x, y, z, rotX, rotY, rotZ) from tsloc's (rotation, translation).
            src = [3, 4, 5, 0, 1, 2]
            for i in range(6):
                for j in range(6):
                    want = covariance[src[i]][src[j]]
                    check(c[6 * i + j] == want,
                          f"covariance ({i}, {j}): {c[6 * i + j]} vs tsloc's ({src[i]}, {src[j]}) {want}")
        else:
            # The report gives the 1σ of x, y, z then of the rotations: the ROS diagonal's roots.
            for i in range(6):
                got = math.sqrt(c[7 * i])
                check(abs(got - sigmas[i]) <= 1e-9 * max(sigmas[i], 1e-12),
                      f"covariance diagonal {i}: 1σ {got} vs tsloc's {sigmas[i]}")
            check(all(abs(c[6 * i + j] - c[6 * j + i]) <= 1e-18 for i in range(6) for j in range(6)),
                  "symmetric")

        check(len(tf.transforms) == 1, f"{len(tf.transforms)} transforms")
        st = tf.transforms[0]
        check((st.header.frame_id, st.child_frame_id) == ("map", "tsloc_station"),
              f"tf {st.header.frame_id} -> {st.child_frame_id}")
        check(abs(st.transform.rotation.w - 1) < 1e-12, "the station is the map's origin")

        status = d.status[0]
        values = {kv.key: kv.value for kv in status.values}
        check(status.level == 0 and values.get("gate_passed") == "true", f"diagnostics {status}")
        # On the global /diagnostics, the namespace in the status's name; the header's frame set.
        check(status.name == "tsloc/robot1: localisation", f"status name {status.name!r}")
        check(d.header.frame_id == "map", f"diagnostics frame_id {d.header.frame_id!r}")
        check(abs(float(values["chi2"]) - chi2) < 1e-3, f"chi2 {values['chi2']}")
        check(int(values["dof"]) == dof, "dof")
        got_targets = [k for k in values if k.startswith("target_")]
        check(len(got_targets) == targets, f"targets {got_targets}")
        if not fastdds:
            graph_check(dp, latched, "/robot1",
                        ["rt/robot1/tsloc/pose", "rt/tf_static", "rt/diagnostics"])
        print(f"ros2 peer ({mode}): pose, covariance in ROS order, /tf_static, diagnostics"
              f"{'' if fastdds else ' and the node on ROS 2' + chr(39) + 's graph'} received by a late "
              f"{peer} subscriber on domain {domain}")
    finally:
        proc.kill()
        proc.wait()
        for h in helpers:
            h.kill()
            h.wait()


if __name__ == "__main__":
    main()
