#!/usr/bin/env python3
"""Independent interop check for the RAPID socket server protocol.

Speaks the protocol the way the lab's existing Python client does: `struct` big-endian packing,
one `send` per request, `time.sleep(0.08)` then a single `recv(4096)`. Run it against
`activetouch abb serve --rapid 127.0.0.1:5000 --time-scale 20` (or any server speaking the
protocol):

    python3 rapid_lab_client.py 127.0.0.1 5000

Exits 0 when every check holds, 1 with a message otherwise.
"""

import math
import socket
import struct
import sys
import time


class Failure(Exception):
    pass


def check(condition, message):
    if not condition:
        raise Failure(message)


class LabClient:
    def __init__(self, host, port):
        self.sock = socket.create_connection((host, port), timeout=10.0)

    def command(self, payload):
        self.sock.send(payload)
        time.sleep(0.08)
        return self.sock.recv(4096)

    def ack(self, reply, name):
        check(len(reply) >= 2, f"{name}: reply too short: {reply!r}")
        (ack,) = struct.unpack(">H", reply[:2])
        return ack

    def expect_ok(self, payload, name, length=2):
        reply = self.command(payload)
        check(self.ack(reply, name) == 1, f"{name}: ack is not 1: {reply!r}")
        check(len(reply) == length, f"{name}: reply has {len(reply)} bytes, expected {length}")
        return reply


def pose_close(a, b, tol=0.05):
    pos = all(abs(x - y) < tol for x, y in zip(a[:3], b[:3]))
    dot = abs(sum(x * y for x, y in zip(a[3:], b[3:])))
    return pos and dot > 1.0 - 1e-4


def run(host, port):
    c = LabClient(host, port)
    checks = 0

    reply = c.command(struct.pack(">H", 0))
    check(c.ack(reply, "get_info") == 1, "get_info: ack is not 1")
    info = reply[2:].decode("ascii")
    check(len(info.split(",")) == 4, f"get_info: expected 4 comma-separated fields: {info!r}")
    checks += 1

    c.expect_ok(struct.pack(">H7f", 4, 0, 0, 0, 1, 0, 0, 0), "set_tool")
    c.expect_ok(struct.pack(">H7f", 5, 0, 0, 0, 1, 0, 0, 0), "set_work_object")
    c.expect_ok(struct.pack(">H2f", 6, 100.0, 50.0), "set_speed")
    c.expect_ok(struct.pack(">HH3f", 7, 1, 0.0, 0.0, 0.0), "set_zone")
    checks += 4

    reply = c.expect_ok(struct.pack(">H", 9), "get_pose", 30)
    start = struct.unpack(">H7f", reply)[1:]
    check(all(math.isfinite(v) for v in start), f"get_pose: non-finite {start}")
    checks += 1

    target = (start[0] + 10.0, start[1] - 5.0, start[2] - 20.0) + tuple(start[3:])
    c.expect_ok(struct.pack(">H7f", 2, *target), "move_linear")
    reply = c.expect_ok(struct.pack(">H", 9), "get_pose", 30)
    now = struct.unpack(">H7f", reply)[1:]
    check(pose_close(now, target), f"move_linear: at {now}, expected {target}")
    checks += 2

    via = (target[0] + 10.0, target[1] + 10.0, target[2]) + tuple(start[3:])
    end = (target[0] + 20.0, target[1], target[2]) + tuple(start[3:])
    c.expect_ok(struct.pack(">H14f", 3, *via, *end), "move_circular")
    reply = c.expect_ok(struct.pack(">H", 9), "get_pose", 30)
    now = struct.unpack(">H7f", reply)[1:]
    check(pose_close(now, end), f"move_circular: at {now}, expected {end}")
    checks += 2

    joints = (5.0, 25.0, 15.0, 0.0, 50.0, 10.0)
    c.expect_ok(struct.pack(">H6f", 1, *joints), "move_joints")
    reply = c.expect_ok(struct.pack(">H", 8), "get_joints", 26)
    got = struct.unpack(">H6f", reply)[1:]
    check(all(abs(a - b) < 0.01 for a, b in zip(got, joints)), f"get_joints: {got} != {joints}")
    checks += 2

    reply = c.command(struct.pack(">H", 42))
    check(reply == struct.pack(">H", 0), f"unknown code: expected ack 0, got {reply!r}")
    checks += 1

    c.sock.send(struct.pack(">H", 99))
    time.sleep(0.08)
    check(c.sock.recv(4096) == b"", "close: the server should close the connection")
    c.sock.close()
    checks += 1

    # The server listens again after close.
    c2 = LabClient(host, port)
    c2.expect_ok(struct.pack(">H", 9), "get_pose after reconnect", 30)
    c2.sock.send(struct.pack(">H", 99))
    c2.sock.close()
    checks += 1
    return checks


def main():
    host = sys.argv[1] if len(sys.argv) > 1 else "127.0.0.1"
    port = int(sys.argv[2]) if len(sys.argv) > 2 else 5000
    try:
        checks = run(host, port)
    except (Failure, OSError, struct.error) as error:
        print(f"rapid interop FAILED: {error}", file=sys.stderr)
        return 1
    print(f"rapid interop: {checks} checks hold")
    return 0


if __name__ == "__main__":
    sys.exit(main())
