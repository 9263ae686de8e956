"""An independent ROS 2 peer for tandem's interop test: CycloneDDS's Python binding, on the
loopback interface only (no multicast, unicast discovery to 127.0.0.1), with the ROS 2 message
types declared as the IDL that rosidl generates for DDS (`pkg::msg::dds_::Name_`) on `rt/...`
topics, CDR (XCDR1) as rmw_cyclonedds uses it.

It plays the robot's side against tandem's executive node:
- publishes a geometry_msgs/PoseStamped (the foot) and a sensor_msgs/JointState;
- publishes a std_msgs/String on tandem's wrench topic (a topic with the wrong type), and on
  tandem's shoe topic a type named geometry_msgs::msg::dds_::PoseStamped_ that holds a string
  (the right name over the wrong layout: samples that do not decode);
- reads tandem's torque command (std_msgs/Float64MultiArray), speech and status
  (std_msgs/String), and lists tandem's publications as CycloneDDS discovered them
  (topic and type names);
- prints one JSON object per line (`{"kind": ..., ...}`), and `{"kind": "done"}` once it has
  read all three topics and tandem's status says it received the foot and the joint state and
  refused a fake shoe pose.

Usage: cyclonedds_peer.py DOMAIN TIMEOUT_S. Exits 0 when done, 2 on timeout.
"""

import json
import os
import sys
import time
from dataclasses import dataclass

DOMAIN = int(sys.argv[1])
TIMEOUT = float(sys.argv[2])

# Loopback only: the one interface is 127.0.0.1 without multicast, discovery by unicast to the
# well-known ports of 127.0.0.1 (participant indices 0..9).
os.environ["CYCLONEDDS_URI"] = """<CycloneDDS xmlns="https://cdds.io/config">
  <Domain id="any">
    <General>
      <Interfaces><NetworkInterface address="127.0.0.1" multicast="false"/></Interfaces>
      <AllowMulticast>false</AllowMulticast>
    </General>
    <Discovery>
      <ParticipantIndex>auto</ParticipantIndex>
      <MaxAutoParticipantIndex>20</MaxAutoParticipantIndex>
      <Peers><Peer address="127.0.0.1"/></Peers>
    </Discovery>
  </Domain>
</CycloneDDS>"""

from cyclonedds.builtin import BuiltinDataReader, BuiltinTopicDcpsPublication  # noqa: E402
from cyclonedds.core import Policy, Qos  # noqa: E402
from cyclonedds.domain import DomainParticipant  # noqa: E402
from cyclonedds.idl import IdlStruct  # noqa: E402
from cyclonedds.idl import types as t  # noqa: E402
from cyclonedds.pub import DataWriter  # noqa: E402
from cyclonedds.sub import DataReader  # noqa: E402
from cyclonedds.topic import Topic  # noqa: E402


def out(**kw):
    print(json.dumps(kw), flush=True)


@dataclass
class Time(IdlStruct, typename="builtin_interfaces::msg::dds_::Time_"):
    sec: t.int32
    nanosec: t.uint32


@dataclass
class Header(IdlStruct, typename="std_msgs::msg::dds_::Header_"):
    stamp: Time
    frame_id: str


@dataclass
class Point(IdlStruct, typename="geometry_msgs::msg::dds_::Point_"):
    x: t.float64
    y: t.float64
    z: t.float64


@dataclass
class Quaternion(IdlStruct, typename="geometry_msgs::msg::dds_::Quaternion_"):
    x: t.float64
    y: t.float64
    z: t.float64
    w: t.float64


@dataclass
class Pose(IdlStruct, typename="geometry_msgs::msg::dds_::Pose_"):
    position: Point
    orientation: Quaternion


@dataclass
class PoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    header: Header
    pose: Pose


@dataclass
class JointState(IdlStruct, typename="sensor_msgs::msg::dds_::JointState_"):
    header: Header
    name: t.sequence[str]
    position: t.sequence[t.float64]
    velocity: t.sequence[t.float64]
    effort: t.sequence[t.float64]


@dataclass
class MultiArrayDimension(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayDimension_"):
    label: str
    size: t.uint32
    stride: t.uint32


@dataclass
class MultiArrayLayout(IdlStruct, typename="std_msgs::msg::dds_::MultiArrayLayout_"):
    dim: t.sequence[MultiArrayDimension]
    data_offset: t.uint32


@dataclass
class Float64MultiArray(IdlStruct, typename="std_msgs::msg::dds_::Float64MultiArray_"):
    layout: MultiArrayLayout
    data: t.sequence[t.float64]


@dataclass
class String(IdlStruct, typename="std_msgs::msg::dds_::String_"):
    data: str


@dataclass
class FakePoseStamped(IdlStruct, typename="geometry_msgs::msg::dds_::PoseStamped_"):
    """The right type name over the wrong layout: samples that cannot decode as a PoseStamped."""

    data: str


XCDR1 = Policy.DataRepresentation(use_cdrv0_representation=True)
RELIABLE = Qos(
    Policy.Reliability.Reliable(max_blocking_time=100_000_000),
    Policy.Durability.Volatile,
    Policy.History.KeepLast(10),
    XCDR1,
)
SENSOR = Qos(
    Policy.Reliability.BestEffort,
    Policy.Durability.Volatile,
    Policy.History.KeepLast(5),
    XCDR1,
)

dp = DomainParticipant(DOMAIN)
foot_w = DataWriter(dp, Topic(dp, "rt/perception/foot_pose", PoseStamped), qos=RELIABLE)
joints_w = DataWriter(dp, Topic(dp, "rt/joint_states", JointState), qos=SENSOR)
wrong_w = DataWriter(dp, Topic(dp, "rt/wrist_ft/wrench", String), qos=SENSOR)
fake_w = DataWriter(dp, Topic(dp, "rt/perception/shoe_pose", FakePoseStamped), qos=SENSOR)
torque_r = DataReader(dp, Topic(dp, "rt/effort_controller/commands", Float64MultiArray), qos=RELIABLE)
say_r = DataReader(dp, Topic(dp, "rt/tts/say", String), qos=RELIABLE)
status_r = DataReader(dp, Topic(dp, "rt/tandem/status", String), qos=RELIABLE)
publications = BuiltinDataReader(dp, BuiltinTopicDcpsPublication)

foot = PoseStamped(
    header=Header(stamp=Time(sec=12, nanosec=345_000_000), frame_id="camera"),
    pose=Pose(
        position=Point(x=0.1, y=-0.2, z=0.3),
        orientation=Quaternion(x=0.0, y=0.0, z=0.6, w=0.8),
    ),
)
joints = JointState(
    header=Header(stamp=Time(sec=7, nanosec=5), frame_id=""),
    name=[f"joint{i}" for i in range(1, 8)],
    position=[0.1 * i for i in range(1, 8)],
    velocity=[-0.01 * i for i in range(1, 8)],
    effort=[1.5 * i for i in range(1, 8)],
)

got = {}
tandem_got_both = False
seen_types = {}
end = time.monotonic() + TIMEOUT
while time.monotonic() < end:
    foot_w.write(foot)
    joints_w.write(joints)
    wrong_w.write(String(data="not a wrench"))
    fake_w.write(FakePoseStamped(data="not a pose"))
    for s in torque_r.take(N=20):
        if "torque" not in got:
            got["torque"] = s
            out(kind="torque", label=[d.label for d in s.layout.dim], data=list(s.data))
    for s in say_r.take(N=20):
        if "say" not in got:
            got["say"] = s
            out(kind="say", data=s.data)
    for s in status_r.take(N=20):
        if "status" not in got:
            got["status"] = s
            out(kind="status", data=s.data)
        try:
            st = json.loads(s.data)
            tandem_got_both = tandem_got_both or bool(
                st.get("foot") and st.get("joints") and st.get("refused_shoe")
            )
        except ValueError:
            pass
    for p in publications.take(N=50):
        if p.topic_name.startswith("rt/") and p.topic_name not in seen_types:
            seen_types[p.topic_name] = p.type_name
            out(kind="publication", topic=p.topic_name, type=p.type_name)
    if len(got) == 3 and tandem_got_both:
        out(kind="done")
        sys.exit(0)
    time.sleep(0.05)
out(kind="timeout", got=sorted(got), tandem_got_both=bool(tandem_got_both))
sys.exit(2)
