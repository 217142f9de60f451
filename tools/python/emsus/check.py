"""Checks a controller script before a run: it exists, imports, has the class (or `step`), and
its `reset` takes the params. Exit 0, else 2 with Python's message.

    python -m emsus.check SCRIPT [CLASS] [PARAMS_FILE]

PARAMS_FILE holds the params as JSON (a file: a large table does not fit on a command line).
"""

import json
import sys

from .parent import end_with_parent
from .user import ControllerError, Corner, load, reset


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    end_with_parent()
    if not 1 <= len(argv) <= 3:
        print("usage: python -m emsus.check SCRIPT [CLASS] [PARAMS_FILE]", file=sys.stderr)
        return 2
    script = argv[0]
    class_name = argv[1] if len(argv) > 1 and argv[1] else None
    if len(argv) > 2:
        with open(argv[2], encoding="utf-8") as f:
            params = json.load(f)
    else:
        params = {}
    try:
        obj = load(script, class_name)
        reset(obj, params, Corner("FL", 0.001, 122.2, 1.8))
    except ControllerError as e:
        print(e, file=sys.stderr)
        return 2
    except Exception as e:
        import traceback

        print(f"{script}: reset(params) raised:\n" + traceback.format_exc(), file=sys.stderr)
        return 2
    try:
        import iceoryx2  # noqa: F401
    except ImportError as e:
        print(f"this Python ({sys.executable}) has no iceoryx2: {e}; install iceoryx2==0.10.0", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
