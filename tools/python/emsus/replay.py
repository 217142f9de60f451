"""Replays a recorded run's controller inputs through Python controllers, without the bus
(`emsus replay RUN_DIR --script FILE` runs it).

    python -m emsus.replay REPLAY.json

REPLAY.json (written by emsus): the inputs file (`controller_inputs.bin` of the run), the output
file, the protocol of `emsus layout --json` (the record format, the drop hash), and per corner the script, class, params, faults and the actuator's limits, as a role file
has them. The commands are written as little-endian f64, corner after corner, one per record, with
the same handling as on the bus: the corner's faults, and NaN for a return that is not a finite
number within the limit.
"""

import struct
import sys

from .faults import CornerFaults
from .parent import config
from .policy import Driver
from .user import ControllerError, Corner, load, reset

def read_records(path, fmt):
    """The records of a controller-inputs file in the format `fmt` (`protocol.replay`)."""
    with open(path, "rb") as f:
        data = f.read()
    if data[:8] != fmt["magic"].encode():
        raise ControllerError(f"{path}: not a controller-inputs file")
    version, size = struct.unpack_from("<II", data, 8)
    record = struct.Struct(fmt["record_struct"])
    if version != fmt["version"] or size != record.size:
        raise ControllerError(
            f"{path}: version {version}, {size}-byte records; expected {fmt['version']}, {record.size}"
        )
    # emsus checked the file before (its count and scenario): the records follow the header.
    head = fmt["header_bytes"]
    return list(record.iter_unpack(memoryview(data)[head : head + (len(data) - head) // size * size]))


def replay_corner(c, records, dt, protocol):
    i = protocol["corners"].index(c["corner"])
    limit = c["max_current_a"]
    user = load(c["script"], c.get("class"))
    reset(user, c.get("params", {}), Corner(c["corner"], dt, c["force_constant_n_per_a"], limit))
    faults = CornerFaults(c.get("faults", []), i, limit, protocol["drop_hash"])
    driver = Driver(user, i, limit, dt, faults)
    return [driver(r[0], r[1:17]) for r in records]


def main(argv=None):
    cfg = config(sys.argv[1:] if argv is None else argv, "python -m emsus.replay REPLAY.json")
    if cfg is None:
        return 2
    try:
        protocol = cfg["layout"]["protocol"]
        records = read_records(cfg["inputs"], protocol["replay"])
        commands = []
        for c in cfg["corners"]:
            commands += replay_corner(c, records, cfg["dt_s"], protocol)
    except ControllerError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    with open(cfg["output"], "wb") as f:
        f.write(struct.pack(f"<{len(commands)}d", *commands))
    return 0


if __name__ == "__main__":
    sys.exit(main())
