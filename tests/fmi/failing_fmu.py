from pythonfmu import Fmi2Causality, Fmi2Slave, Real
from pythonfmu.enums import Fmi2Status


class Failing(Fmi2Slave):
    """A controller FMU that commands 0.5 A until `fail_at_s`, then fails its step (do_step
    returns False, which pythonfmu reports as an error status)."""

    author = "emsus"
    description = "Fails its step from fail_at_s on"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.fail_at_s = 1.0
        self.body_m_per_s = 0.0
        self.current_a = 0.0
        self.register_variable(Real("fail_at_s", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(Real("body_m_per_s", causality=Fmi2Causality.input))
        self.register_variable(Real("current_a", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time >= self.fail_at_s:
            self.log("the controller's sensor is gone", status=Fmi2Status.error)
            return False
        self.current_a = 0.5
        return True
