from pythonfmu import Fmi2Causality, Fmi2Slave, Real


class Skyhook(Fmi2Slave):
    """Skyhook damping at one corner: I = clamp(-(c / k_f) v_body, -limit, limit)."""

    author = "emsus"
    description = "Skyhook current command from the body velocity above the strut"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.skyhook_n_s_per_m = 2500.0
        self.force_constant_n_per_a = 122.2
        self.max_current_a = 1.8
        self.body_m_per_s = 0.0
        self.current_a = 0.0
        self.register_variable(Real("skyhook_n_s_per_m", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(Real("force_constant_n_per_a", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(Real("max_current_a", causality=Fmi2Causality.parameter, variability="fixed"))
        self.register_variable(Real("body_m_per_s", causality=Fmi2Causality.input))
        self.register_variable(Real("current_a", causality=Fmi2Causality.output))

    def do_step(self, current_time, step_size):
        if current_time == 0.0:
            # Goes to the importer's logger (emsus: the corner's controller log).
            self.log(f"skyhook FMU: {self.skyhook_n_s_per_m} N s/m, first step of {step_size} s")
        a = self.skyhook_n_s_per_m / self.force_constant_n_per_a
        u = -a * self.body_m_per_s
        self.current_a = min(max(u, -self.max_current_a), self.max_current_a)
        return True
