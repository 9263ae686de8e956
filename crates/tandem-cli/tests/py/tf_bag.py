"""Writes kinesthetic demonstrations as a rosbag2 bag (MCAP storage) with the independent
`rosbags` library: `/tf` messages of `tf2_msgs/msg/TFMessage` from the Humble typestore.

Usage: tf_bag.py IN.json OUT_DIR

IN.json: {"samples": [{"t": seconds, "transforms": [[parent, child, [x, y, z], [w, x, y, z]], ...]},
...]}, one /tf message per sample, stamped and logged at t. OUT_DIR is the rosbag2 directory
(metadata.yaml and one .mcap file); prints the .mcap file's path.
"""

import json
import sys
from pathlib import Path

from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore


def main(src, out):
    ts = get_typestore(Stores.ROS2_HUMBLE)
    T = ts.types
    tfm = T["tf2_msgs/msg/TFMessage"]
    samples = json.loads(Path(src).read_text())["samples"]
    with Writer(Path(out), version=9, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/tf", tfm.__msgtype__, typestore=ts)
        for s in samples:
            ns = round(s["t"] * 1e9)
            stamp = T["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            trs = []
            for parent, child, p, q in s["transforms"]:
                trs.append(
                    T["geometry_msgs/msg/TransformStamped"](
                        header=T["std_msgs/msg/Header"](stamp=stamp, frame_id=parent),
                        child_frame_id=child,
                        transform=T["geometry_msgs/msg/Transform"](
                            translation=T["geometry_msgs/msg/Vector3"](x=p[0], y=p[1], z=p[2]),
                            rotation=T["geometry_msgs/msg/Quaternion"](x=q[1], y=q[2], z=q[3], w=q[0]),
                        ),
                    )
                )
            w.write(conn, ns, ts.serialize_cdr(tfm(transforms=trs), tfm.__msgtype__))
    mcaps = sorted(Path(out).glob("*.mcap"))
    print(mcaps[0])


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2])
