"""The car FMU in FMPy, a tool emsus did not write: validate it, then simulate it with the current
commands of an emsus run (FMPy's fixed step = the run's step) and compare with the run's
timeseries.csv bit for bit.

    python car_in_fmpy.py CAR.fmu RUN/timeseries.csv [START_VALUES_JSON]

Prints one JSON object: the validation's problems, the rows compared, the mismatches (at most
ten), FMPy's steps per second.
"""

import json
import sys
import time

import numpy as np
from fmpy import read_model_description, simulate_fmu
from fmpy.validation import validate_fmu

# The actuator's quantities at time t_{k+1} are those of the step from t_k (the row before).
HELD = ("current_", "command_", "force_", "voltage_", "power_", "copper_", "mechanical_")


def main(fmu, csv, start_values="{}"):
    problems = validate_fmu(fmu)
    header = open(csv).readline().strip().split(",")
    rows = np.loadtxt(csv, delimiter=",", skiprows=1, dtype=np.float64)
    col = {name: i for i, name in enumerate(header)}
    md = read_model_description(fmu)
    dt = float(md.defaultExperiment.stepSize)
    stop = float(md.defaultExperiment.stopTime)
    corners = ("fl", "fr", "rl", "rr")
    # The run's commands drive the car; a car with its controllers baked in has no inputs.
    signals = None
    if any(v.causality == "input" for v in md.modelVariables):
        signals = np.zeros(len(rows), dtype=[("time", np.float64)] + [(f"current_command_{c}", np.float64) for c in corners])
        signals["time"] = rows[:, col["t"]]
        for c in corners:
            signals[f"current_command_{c}"] = rows[:, col[f"command_{c}"]]
    outputs = [name for name in header if name != "t"]
    start = time.perf_counter()
    result = simulate_fmu(
        fmu,
        start_time=0.0,
        stop_time=stop,
        step_size=dt,
        output_interval=dt,
        input=signals,
        output=outputs,
        start_values=json.loads(start_values),
        validate=True,
    )
    wall = time.perf_counter() - start
    mismatches = []
    compared = 0
    for j in range(1, len(result)):
        for name in outputs:
            k = j - 1 if name.startswith(HELD) else j
            got, want = result[name][j], rows[k, col[name]]
            compared += 1
            if got.tobytes() != np.float64(want).tobytes() and len(mismatches) < 10:
                mismatches.append({"row": j, "name": name, "fmu": repr(float(got)), "run": repr(float(want))})
    print(json.dumps({
        "problems": [str(p) for p in problems],
        "rows": len(result),
        "compared": compared,
        "mismatches": mismatches,
        "steps_per_s": (len(result) - 1) / wall,
    }))


if __name__ == "__main__":
    main(*sys.argv[1:])
