"""The scenario's Python controllers for an in-process run of the command line (`emsus run
--in-process`, `compare`, `sweep`, `tune`), driven over a pipe by the Rust runner:

    python -m emsus.inprocess CONFIG.json

CONFIG.json (written by emsus): the time step, the drop faults' hash and, per corner (FL FR RL
RR), its controller's kind and the document of a Python controller's role file, as
`emsus._core.corners` gives it. Each step emsus writes the step and the four corners' 16
measurements to standard input (little-endian `<Q16d`, 136 bytes) and reads four currents from
standard output (`<4d`: NaN at a corner that is not Python's, or whose return is no finite
current within the limit). The controllers are driven as `emsus.run` drives them (`emsus.policy.
Driver`: the corner's faults, the return checked), so the commands are the bus run's. What a
controller raises ends this process (exit 3, its traceback on standard error).
"""

import json
import math
import struct
import sys
import traceback

from .parent import end_with_parent
from .user import ControllerError

REQUEST = struct.Struct("<Q16d")
ANSWER = struct.Struct("<4d")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    end_with_parent()
    if len(argv) != 1:
        print("usage: python -m emsus.inprocess CONFIG.json", file=sys.stderr)
        return 2
    with open(argv[0], encoding="utf-8") as f:
        doc = json.load(f)
    from .api import _drivers

    try:
        drivers = _drivers(doc, None)
    except ControllerError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    active = [(i, d) for i, d in enumerate(drivers) if d is not None]
    read, write = sys.stdin.buffer.read, sys.stdout.buffer.write
    flush = sys.stdout.buffer.flush
    currents = [math.nan] * 4
    while True:
        request = read(REQUEST.size)
        if len(request) < REQUEST.size:
            return 0
        k, *values = REQUEST.unpack(request)
        try:
            for i, d in active:
                currents[i] = d(k, values)
        except Exception:
            print(f"a Python controller raised at step {k}:\n{traceback.format_exc().rstrip()}", file=sys.stderr)
            return 3
        write(ANSWER.pack(*currents))
        flush()


if __name__ == "__main__":
    sys.exit(main())
