"""Checks activetouch-ros's ROS 2 type hashes (REP-2011) against rosbags' own implementation.

Usage: type_hashes.py HASHES.json MSG_DIR. HASHES.json maps each type name to the hash the
crate computes; standard types are hashed from rosbags' ROS 2 Jazzy store (the real message
definitions, so a field that differs from ROS 2's own shows up here), the project's from the
package's .msg files. Prints one line per type and exits 1 on any mismatch.
"""

import json
import sys
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore


def main() -> int:
    ours = json.loads(Path(sys.argv[1]).read_text())
    store = get_typestore(Stores.ROS2_JAZZY)
    own = {}
    for path in sorted(Path(sys.argv[2]).glob("*.msg")):
        own.update(get_types_from_msg(path.read_text(), f"activetouch_msgs/msg/{path.stem}"))
    store.register(own)
    bad = 0
    for name, hash_ in sorted(ours.items()):
        theirs = store.hash_rihs01(name)
        ok = theirs == hash_
        bad += not ok
        print(f"{'ok' if ok else 'MISMATCH'} {name} {hash_}" + ("" if ok else f" rosbags {theirs}"))
    return 1 if bad else 0


if __name__ == "__main__":
    sys.exit(main())
