#!/usr/bin/env python3
"""An independent Zenoh peer (eclipse-zenoh) that subscribes to an activetouch robot node's pose
topic as a ROS 2 node on rmw_zenoh would — the exact key expression, its type hash computed
by rosbags (REP-2011) — decodes the first sample as geometry_msgs/msg/PoseStamped with rosbags'
CDR decoder, and reads rmw_zenoh's attachment (int64 sequence number, int64 source timestamp,
then the 16-byte GID as a sequence: LEB128 length, bytes).

usage: zenoh_pose_subscriber.py tcp/HOST:PORT [NAME]
Then it asks for the liveliness tokens of rmw_zenoh's graph (`@ros2_lv/0/**`), as `ros2 topic
list` does.

prints `subscribed`, then one JSON line (frame_id, x, y, z in m, qx, qy, qz, qw, sequence_number,
source_timestamp, gid_len, tokens); exit 1 when nothing arrives within 60 s.
"""
import json
import struct
import sys
import time

import zenoh
from rosbags.typesys import Stores, get_typestore


def main():
    endpoint = sys.argv[1]
    name = sys.argv[2] if len(sys.argv) > 2 else "arm"
    conf = zenoh.Config()
    conf.insert_json5("mode", '"peer"')
    conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    session = zenoh.open(conf)
    typestore = get_typestore(Stores.ROS2_JAZZY)
    # rmw_zenoh's layout: domain / topic / DDS type name / type hash.
    type_hash = typestore.hash_rihs01("geometry_msgs/msg/PoseStamped")
    key = f"0/activetouch/{name}/pose/geometry_msgs::msg::dds_::PoseStamped_/{type_hash}"
    sub = session.declare_subscriber(key)
    print("subscribed", flush=True)
    deadline = time.time() + 60
    while time.time() < deadline:
        sample = sub.try_recv()
        if sample is None:
            time.sleep(0.01)
            continue
        msg = typestore.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/PoseStamped")
        p, q = msg.pose.position, msg.pose.orientation
        attachment = sample.attachment.to_bytes() if sample.attachment is not None else b""
        if len(attachment) < 17:
            sys.exit(f"attachment of {len(attachment)} bytes: rmw_zenoh needs one")
        sequence_number, source_timestamp = struct.unpack_from("<qq", attachment)
        gid_len = attachment[16]
        if len(attachment) != 17 + gid_len:
            sys.exit(f"attachment of {len(attachment)} bytes for a GID of {gid_len}")
        tokens = []
        for reply in session.liveliness().get("@ros2_lv/0/**", timeout=10.0):
            if reply.ok is not None:
                tokens.append(str(reply.ok.key_expr))
        print(json.dumps({"frame_id": msg.header.frame_id, "x": p.x, "y": p.y, "z": p.z,
                          "qx": q.x, "qy": q.y, "qz": q.z, "qw": q.w,
                          "sequence_number": sequence_number,
                          "source_timestamp": source_timestamp, "gid_len": gid_len,
                          "tokens": sorted(tokens)}),
              flush=True)
        session.close()
        return
    sys.exit("no pose sample within 60 s")


if __name__ == "__main__":
    main()
