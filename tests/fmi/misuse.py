"""The car FMU used wrongly through FMPy's FMU2Slave: each call fails with fmi2Error and says why
through the importer's logger; nothing crashes, and the FMU goes on stepping after.

    python misuse.py CAR.fmu

Prints one JSON object: per case, the status FMPy saw and what the FMU logged.
"""

import contextlib
import io
import json
import shutil
import sys

from fmpy import extract, read_model_description
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import FMU2Slave


def main(path):
    md = read_model_description(path)
    unzipdir = extract(path)
    refs = {v.name: v.valueReference for v in md.modelVariables}
    dt = float(md.defaultExperiment.stepSize)
    stop = float(md.defaultExperiment.stopTime)
    fmu = FMU2Slave(guid=md.guid, unzipDirectory=unzipdir, modelIdentifier=md.coSimulation.modelIdentifier, instanceName="car")
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    cases = {
        "a step of 1.5 dt": lambda: fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=1.5 * dt),
        "a step from the wrong time": lambda: fmu.doStep(currentCommunicationPoint=5 * dt, communicationStepSize=dt),
        "a parameter after initialisation": lambda: fmu.setReal([refs["vehicle.body_mass_kg"]], [1500.0]),
        "an output set": lambda: fmu.setReal([refs["heave_acc"]], [1.0]),
        "an unknown value reference": lambda: fmu.getReal([100000]),
        "past the road's end": lambda: fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=stop + dt),
    }
    out = {}
    for name, call in cases.items():
        log = io.StringIO()
        status = "ok"
        with contextlib.redirect_stdout(log):
            try:
                call()
            except FMICallException as e:
                status = ["ok", "warning", "discard", "error", "fatal", "pending"][e.status]
        out[name] = {"status": status, "log": log.getvalue().strip()}
    # Still usable: one whole step.
    fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=dt)
    out["then a step"] = {"status": "ok", "log": str(fmu.getReal([refs["heave_acc"]])[0])}
    fmu.terminate()
    fmu.freeInstance()
    shutil.rmtree(unzipdir, ignore_errors=True)
    print(json.dumps(out))


if __name__ == "__main__":
    main(*sys.argv[1:])
