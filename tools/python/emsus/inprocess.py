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
controller raises ends this process (exit 3, its traceback on standard error). A request of step
2**64 - 1 holds the length of the JSON of the next run's controllers, which follows it (the same process
serves the runs of a sweep one after another), and is answered with four NaN once they are loaded.
"""

import json
import math
import os
import select
import struct
import sys
import time
import traceback

from .parent import config
from .user import ControllerError

REQUEST = struct.Struct("<Q16d")
# How long the next step is waited for awake (yielding) before the wait sleeps: a process woken
# from sleep can take a millisecond on a virtual machine whose idle CPU halts.
AWAKE_S = 0.01


def receive(fd, n):
    """`n` bytes from the non-blocking `fd`, or None at its end."""
    data, start = b"", None
    while len(data) < n:
        try:
            chunk = os.read(fd, n - len(data))
        except BlockingIOError:
            now = time.perf_counter()
            if start is None:
                start = now
            if now - start < AWAKE_S:
                os.sched_yield()
            else:
                select.select([fd], [], [])
            continue
        if not chunk:
            return None
        data += chunk
    return data

ANSWER = struct.Struct("<4d")
# The step of a request that carries the next run's controllers instead: in its first value's
# bytes the length of their JSON, which follows the request.
CONFIGURE = 2**64 - 1


def main(argv=None):
    doc = config(sys.argv[1:] if argv is None else argv, "python -m emsus.inprocess CONFIG.json")
    if doc is None:
        return 2
    from .api import _drivers

    try:
        drivers = _drivers(doc, None)
    except ControllerError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    active = [(i, d) for i, d in enumerate(drivers) if d is not None]
    write, flush = sys.stdout.buffer.write, sys.stdout.buffer.flush
    # The next step is waited for awake, as emsus waits for the answer (see `receive`).
    fd = sys.stdin.fileno()
    os.set_blocking(fd, False)
    currents = [math.nan] * 4
    while True:
        request = receive(fd, REQUEST.size)
        if request is None:
            return 0
        k, *values = REQUEST.unpack(request)
        if k == CONFIGURE:
            # The next run's controllers, loaded anew: its JSON's length, then it.
            (size,) = struct.unpack_from("<Q", request, 8)
            try:
                drivers = _drivers(json.loads(receive(fd, size) or b"{}"), None)
            except ControllerError as e:
                print(f"error: {e}", file=sys.stderr)
                return 2
            active = [(i, d) for i, d in enumerate(drivers) if d is not None]
            currents = [math.nan] * 4
            write(ANSWER.pack(*currents))
            flush()
            continue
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
