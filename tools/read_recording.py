"""Prints one entity of an emsus recording as CSV: `step` and its scalars, one row per step.

    python tools/read_recording.py RECORDING.rrd [ENTITY]     (default: /deflection)

Needs rerun-sdk==0.36.3 (tools/rerun-cli.sh installs it; run this with the python beside the
`rerun` it prints). The entities and their series are listed in the README.
"""

import sys

from rerun.experimental import RrdReader


def read(path, entity):
    steps, rows = [], []
    for chunk in RrdReader(path).stream().to_chunks():
        batch = chunk.to_record_batch()
        # The static chunk of an entity holds its series' names; the others hold its data.
        if chunk.entity_path == entity and "step" in batch.schema.names:
            steps += batch.column("step").to_pylist()
            rows += batch.column("Scalars:scalars").to_pylist()
    return sorted(zip(steps, rows))


if __name__ == "__main__":
    path = sys.argv[1]
    entity = sys.argv[2] if len(sys.argv) > 2 else "/deflection"
    for step, values in read(path, entity):
        print(",".join([str(step)] + [repr(v) for v in values]))
