"""The car FMU and a skyhook controller FMU built by pythonfmu (neither emsus nor FMPy wrote
it), stepped together from Python through FMPy's own FMU2Slave (FMU3Slave for an FMI 3.0 car),
values passed between them every step; emsus is not running. As a Simulink or Modelica user would
set it up.

    python cosim_skyhook.py CAR.fmu SKYHOOK.fmu

Prints one JSON object: the rows, the body's heave acceleration RMS, steps per second.
"""

import json
import math
import shutil
import sys
import time

from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave


class Fmi3:
    """An FMU3Slave with FMU2Slave's names for the calls used here."""

    def __init__(self, fmu):
        self.fmu = fmu

    def getReal(self, vrs):
        return self.fmu.getFloat64(vrs)

    def setReal(self, vrs, values):
        self.fmu.setFloat64(vrs, values)

    def doStep(self, **kwargs):
        self.fmu.doStep(**kwargs)

    def terminate(self):
        self.fmu.terminate()

    def freeInstance(self):
        self.fmu.freeInstance()


def load(path, name):
    md = read_model_description(path)
    unzipdir = extract(path)
    kind = FMU3Slave if md.fmiVersion.startswith("3") else FMU2Slave
    fmu = kind(
        guid=md.guid,
        unzipDirectory=unzipdir,
        modelIdentifier=md.coSimulation.modelIdentifier,
        instanceName=name,
    )
    fmu.instantiate()
    if kind is FMU2Slave:
        fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    refs = {v.name: v.valueReference for v in md.modelVariables}
    return md, unzipdir, (fmu if kind is FMU2Slave else Fmi3(fmu)), refs


def main(car_path, skyhook_path):
    md, car_dir, car, c = load(car_path, "car")
    dt = float(md.defaultExperiment.stepSize)
    steps = round(float(md.defaultExperiment.stopTime) / dt)
    corners = ("fl", "fr", "rl", "rr")
    hooks = [load(skyhook_path, f"skyhook_{x}") for x in corners]
    velocity = [c[f"body_m_per_s_{x}"] for x in corners]
    command = [c[f"current_command_{x}"] for x in corners]
    heave = []
    start = time.perf_counter()
    t = 0.0
    for k in range(steps + 1):
        heave.append(car.getReal([c["heave_acc"]])[0])
        if k == steps:
            break
        v = car.getReal(velocity)
        currents = []
        for (_, _, hook, h), vi in zip(hooks, v):
            hook.setReal([h["body_m_per_s"]], [vi])
            hook.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
            currents.append(hook.getReal([h["current_a"]])[0])
        car.setReal(command, currents)
        car.doStep(currentCommunicationPoint=t, communicationStepSize=dt)
        t = (k + 1) * dt
    wall = time.perf_counter() - start
    for _, unzipdir, fmu, _ in [(md, car_dir, car, c)] + hooks:
        fmu.terminate()
        fmu.freeInstance()
        shutil.rmtree(unzipdir, ignore_errors=True)
    rms = math.sqrt(sum(x * x for x in heave) / len(heave))
    print(json.dumps({"rows": len(heave), "heave_acc_rms": rms, "steps_per_s": steps / wall}))


if __name__ == "__main__":
    main(*sys.argv[1:])
