"""Reads an episode's bag (`tandem run --bag`) with the independent `rosbags` library.

Usage: episode_bag.py BAG.mcap

The message types come from the definitions stored in the bag only (an empty default typestore).
Prints one JSON object: `topics` (name -> [msgtype, count]), `say` ([log time ns, text] per
/tts/say message), `status` ([log time ns, payload] per /tandem/status message, the payload
parsed as JSON) and `joint_states` (how many /joint_states messages, and the first and last log
times in ns).
"""

import json
import sys
from pathlib import Path

from rosbags.highlevel import AnyReader
from rosbags.typesys import Stores, get_typestore


def main(path):
    out = {"topics": {}, "say": [], "status": [], "joint_states": [0, None, None]}
    with AnyReader([Path(path)], default_typestore=get_typestore(Stores.EMPTY)) as r:
        for c in r.connections:
            out["topics"][c.topic] = [c.msgtype, c.msgcount]
        wanted = [c for c in r.connections if c.topic in ("/tts/say", "/tandem/status", "/joint_states")]
        js = out["joint_states"]
        for conn, t, raw in r.messages(connections=wanted):
            if conn.topic == "/joint_states":
                js[0] += 1
                js[1] = t if js[1] is None else js[1]
                js[2] = t
                continue
            m = r.deserialize(raw, conn.msgtype)
            if conn.topic == "/tts/say":
                out["say"].append([t, m.data])
            else:
                out["status"].append([t, json.loads(m.data)])
    print(json.dumps(out))


if __name__ == "__main__":
    main(sys.argv[1])
