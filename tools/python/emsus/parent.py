"""Ending with the emsus process that started this one (the check of a script, a replay)."""

import ctypes
import os
import signal
import sys

# prctl(2): the signal this process gets when the thread that started it ends.
PR_SET_PDEATHSIG = 1


def end_with_parent():
    """Asks Linux to kill this process when the emsus named by EMSUS_PARENT_PID ends, and ends at
    once if it is gone already; a process started by hand (no variable) is left as it is."""
    want = os.environ.pop("EMSUS_PARENT_PID", None)
    if not want:
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(PR_SET_PDEATHSIG, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):
        pass
    if str(os.getppid()) != want:
        sys.exit(1)


def config(argv, usage):
    """The JSON document a helper's one argument names, once the helper ends with emsus; None (with
    the usage printed) when it is not given one argument."""
    import json

    end_with_parent()
    if len(argv) != 1:
        print(f"usage: {usage}", file=sys.stderr)
        return None
    with open(argv[0], encoding="utf-8") as f:
        return json.load(f)
