#!/usr/bin/env python3
"""Reads an activetouch MCAP recording with two readers independent of activetouch and checks it
against the run's JSON log.

Reader 1: `mcap` + `mcap-ros2-support` (decodes CDR from the `ros2msg` schemas in the file).
Reader 2: `rosbags` (its own MCAP reader, its own message-definition parser and CDR decoder).

Both must decode every message of every topic, and find the JSON log's steps (commanded and
measured positions), its decisions and its status; the measured poses must be the steps' sensor
positions. Positions are metres in the MCAP and millimetres in the log (REP-103). Every channel
carries its type's REP-2011 hash (`topic_type_hash`, as rosbag2 writes it), which must be the
one rosbags computes from the schema in the file.

usage: read_recording.py RUN.mcap RUN.json   (exit 0 and a JSON summary on stdout when all agree)
"""
import json
import math
import sys
from pathlib import Path


def close(a, b, tol=1e-9):
    if a is None or b is None:
        return a is None and b is None
    if isinstance(a, float) and math.isnan(a):
        return b is None or (isinstance(b, float) and math.isnan(b))
    return abs(a - b) <= tol * max(1.0, abs(a), abs(b))


def check(cond, what):
    if not cond:
        raise SystemExit(f"mismatch: {what}")


def compare(reader, messages, log):
    """messages: topic -> list of decoded messages (attribute access)."""
    steps = log.get("steps", [])
    follow = messages.get("/activetouch/follow/step", [])
    check(len(follow) == len(steps), f"{reader}: {len(follow)} step messages, {len(steps)} steps in the log")
    for m, s in zip(follow, steps):
        check(m.tap == s["tap"], f"{reader}: step tap {m.tap} vs {s['tap']}")
        for k, (mx, my) in (("commanded_mm", (m.commanded.x, m.commanded.y)), ("sensor_mm", (m.sensor.x, m.sensor.y))):
            check(close(mx * 1000, s[k][0]) and close(my * 1000, s[k][1]), f"{reader}: step {m.tap} {k}")
        check(close(math.degrees(m.map_angle), s["map_angle_deg"]), f"{reader}: step {m.tap} map angle")
        check(bool(m.decided) == s["decided"], f"{reader}: step {m.tap} decided")
        check(bool(m.has_truth) == (s["truth"] is not None), f"{reader}: step {m.tap} truth")
    decisions = log.get("decisions", [])
    dec = messages.get("/activetouch/decision", [])
    check(len(dec) == len(decisions), f"{reader}: {len(dec)} decision messages, {len(decisions)} in the log")
    for m, d in zip(dec, decisions):
        check(m.tap == d["tap"], f"{reader}: decision tap")
        check(close(math.degrees(m.angle), d["angle_deg"]), f"{reader}: decision {m.tap} angle")
        check(close(m.probability, d["probability"]), f"{reader}: decision {m.tap} probability")
        check(close(m.sensor.x * 1000, d["sensor_mm"][0]) and close(m.sensor.y * 1000, d["sensor_mm"][1]), f"{reader}: decision {m.tap} position")
        check(bool(m.forced) == d["forced"], f"{reader}: decision {m.tap} forced")
    measured = messages.get("/activetouch/pose/measured", [])
    if measured:
        check(len(measured) == len(steps), f"{reader}: {len(measured)} measured poses, {len(steps)} steps")
        for m, s in zip(measured, steps):
            p = m.pose.position
            check(close(p.x * 1000, s["sensor_mm"][0], 1e-6) and close(p.y * 1000, s["sensor_mm"][1], 1e-6), f"{reader}: measured pose at tap {s['tap']}")
            q = m.pose.orientation
            check(close(q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w, 1.0, 1e-9), f"{reader}: unit quaternion")
    taps = messages.get("/activetouch/tap", [])
    if taps:
        check(len(taps) == len(steps), f"{reader}: {len(taps)} taps, {len(steps)} steps")
    for m, s in zip(taps, steps):
        check(len(m.values) == m.n_samples * m.n_dims, f"{reader}: tap {m.index} size")
        p = m.pose.position
        check(close(p.x * 1000, s["sensor_mm"][0], 1e-6) and close(p.y * 1000, s["sensor_mm"][1], 1e-6), f"{reader}: tap {m.index} pose")
    commanded = [(m.pose.position.x * 1000, m.pose.position.y * 1000) for m in messages.get("/activetouch/pose/commanded", [])]
    if commanded:
        it = iter(commanded)
        for s in steps:
            x, y = s["commanded_mm"]
            check(any(close(cx, x, 1e-6) and close(cy, y, 1e-6) for cx, cy in it), f"{reader}: step {s['tap']} commanded pose")
    status = messages.get("/activetouch/status", [])
    check(len(status) == 1 and status[0].status == log["status"], f"{reader}: status")
    return {
        "steps": len(follow),
        "decisions": len(dec),
        "measured_poses": len(measured),
        "commanded_poses": len(messages.get("/activetouch/pose/commanded", [])),
        "taps": len(taps),
        "beliefs": len(messages.get("/activetouch/belief", [])),
        "status": status[0].status,
    }


def read_with_mcap(path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out, total, hashes = {}, 0, {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        for schema, channel, _message, decoded in reader.iter_decoded_messages():
            check(schema.encoding == "ros2msg" and channel.message_encoding == "cdr", "encodings")
            out.setdefault(channel.topic, []).append(decoded)
            hashes[channel.topic] = channel.metadata.get("topic_type_hash")
            total += 1
    return out, total, hashes


def read_with_rosbags(path):
    from rosbags.highlevel import AnyReader

    out, total = {}, 0
    with AnyReader([Path(path)]) as reader:
        for connection, _timestamp, raw in reader.messages():
            out.setdefault(connection.topic, []).append(reader.deserialize(raw, connection.msgtype))
            total += 1
        hashes = {c.topic: reader.typestore.hash_rihs01(c.msgtype) for c in reader.connections}
    return out, total, hashes


def main():
    mcap_path, log_path = sys.argv[1], sys.argv[2]
    log = json.loads(Path(log_path).read_text())
    summary, hashes = {}, {}
    for name, read in (("mcap", read_with_mcap), ("rosbags", read_with_rosbags)):
        messages, total, hashes[name] = read(mcap_path)
        summary[name] = compare(name, messages, log)
        summary[name]["messages"] = total
    check(summary["mcap"] == summary["rosbags"], f"the two readers disagree: {summary}")
    for topic, recorded in hashes["mcap"].items():
        check(recorded == hashes["rosbags"][topic],
              f"{topic}: topic_type_hash {recorded}, rosbags computes {hashes['rosbags'][topic]}")
    summary["type_hashes_checked"] = len(hashes["mcap"])
    print(json.dumps(summary))


if __name__ == "__main__":
    main()
