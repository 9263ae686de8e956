"""Reads a tandem bag with the independent `rosbags` library and prints what it found as JSON.

Usage: read_bag.py BAG.mcap

The message types are built from the definitions stored in the bag only (an empty default
typestore), so a schema that `rosbags` cannot parse, or a CDR payload that does not match its
schema, fails here. Prints one JSON object: the topics with their types and counts, and the
decoded values the Rust test compares with what it wrote.
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_typestore


def stamp(h):
    return h.stamp.sec * 1_000_000_000 + h.stamp.nanosec


def main(path):
    out = {"topics": {}, "qos": {}}
    # The plain rosbag2 reader: topics, types, counts, QoS as parsed by rosbags.
    with Reader(Path(path)) as r:
        out["message_count"] = r.message_count
        out["duration"] = r.duration
        for c in r.connections:
            out["topics"][c.topic] = [c.msgtype, c.msgcount]
            q = c.ext.offered_qos_profiles
            out["qos"][c.topic] = [str(q[0].reliability), q[0].depth] if q else None
    # Decoding, with the types from the bag's own definitions.
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as r:
        joints, foot, say, heard, status, tf_children, markers, path_len = [], [], [], [], [], set(), [], []
        wrench, torque, gripper = [], [], []
        for conn, t, raw in r.messages():
            m = r.deserialize(raw, conn.msgtype)
            if conn.topic == "/joint_states":
                joints.append({"t": t, "stamp": stamp(m.header), "name": list(m.name),
                               "position": [float(x) for x in m.position],
                               "effort": [float(x) for x in m.effort]})
            elif conn.topic == "/perception/foot_pose":
                p = m.pose.position
                o = m.pose.orientation
                foot.append({"t": t, "stamp": stamp(m.header), "frame": m.header.frame_id,
                             "p": [p.x, p.y, p.z], "q": [o.x, o.y, o.z, o.w]})
            elif conn.topic == "/tts/say":
                say.append([t, m.data])
            elif conn.topic == "/speech/heard":
                heard.append([t, m.data])
            elif conn.topic == "/tandem/status":
                status.append([t, json.loads(m.data)])
            elif conn.topic == "/tf":
                for tr in m.transforms:
                    tf_children.add(tr.header.frame_id + ">" + tr.child_frame_id)
            elif conn.topic == "/tandem/hsmm_gaussians":
                markers.append([[k.action, k.type, k.scale.x, k.scale.y, k.scale.z] for k in m.markers])
            elif conn.topic == "/tandem/lqt_reference":
                path_len.append(len(m.poses))
            elif conn.topic == "/wrist_ft/wrench":
                wrench.append([m.header.frame_id, m.wrench.force.z])
            elif conn.topic == "/effort_controller/commands":
                torque.append([float(x) for x in m.data])
            elif conn.topic == "/gripper/state":
                gripper.append([list(m.name), [float(x) for x in m.position]])
        out.update(joints=joints, foot=foot, say=say, heard=heard, status=status,
                   tf=sorted(tf_children), markers=markers, path=path_len,
                   wrench=wrench[:3], torque=torque[:3], gripper=gripper[-1:])
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
