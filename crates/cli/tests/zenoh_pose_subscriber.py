#!/usr/bin/env python3
"""An independent Zenoh peer (eclipse-zenoh) that subscribes to an activetouch robot node's pose
topic and decodes the first sample as geometry_msgs/msg/PoseStamped with rosbags' CDR decoder.

usage: zenoh_pose_subscriber.py tcp/HOST:PORT [NAME]
prints `subscribed`, then one JSON line (frame_id, x, y, z in m, qx, qy, qz, qw); exit 1 when
nothing arrives within 60 s.
"""
import json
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
    # rmw_zenoh's layout: domain / topic / DDS type name / type hash (any).
    key = f"0/activetouch/{name}/pose/geometry_msgs::msg::dds_::PoseStamped_/*"
    sub = session.declare_subscriber(key)
    print("subscribed", flush=True)
    typestore = get_typestore(Stores.ROS2_HUMBLE)
    deadline = time.time() + 60
    while time.time() < deadline:
        sample = sub.try_recv()
        if sample is None:
            time.sleep(0.01)
            continue
        msg = typestore.deserialize_cdr(sample.payload.to_bytes(), "geometry_msgs/msg/PoseStamped")
        p, q = msg.pose.position, msg.pose.orientation
        print(json.dumps({"frame_id": msg.header.frame_id, "x": p.x, "y": p.y, "z": p.z,
                          "qx": q.x, "qy": q.y, "qz": q.z, "qw": q.w}), flush=True)
        session.close()
        return
    sys.exit("no pose sample within 60 s")


if __name__ == "__main__":
    main()
