"""The test plant of rcdpr-fmi-host written for pythonfmu (FMI 2.0 Co-Simulation): a point
mass on four zero-rest-length springs towards anchors (q[i], q[4+i]) with stiffness
k * health[i], damping c; the same model as tests/fmus/springs.c, integrated with explicit
Euler in ten substeps per communication step (any scheme will do: check.py runs this very
class in Python and the host must reproduce it exactly)."""

from pythonfmu import Fmi2Causality, Fmi2Slave, Fmi2Variability, Real


class Springs(Fmi2Slave):
    author = "rcdpr"
    description = "point mass on four springs (test plant)"

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.m = 2.0
        self.k = 25.0
        self.c = 3.0
        self.x0 = 0.0
        self.y0 = 0.0
        self.q = [0.0] * 8
        self.health = [1.0] * 4
        self.x = 0.0
        self.y = 0.0
        self.phi = 0.0
        self.vx = 0.0
        self.vy = 0.0
        self.omega = 0.0
        for name in ["m", "k", "c", "x0", "y0"]:
            self.register_variable(
                Real(name, causality=Fmi2Causality.parameter, variability=Fmi2Variability.fixed)
            )
        for i in range(8):
            self.register_variable(
                Real(f"q[{i + 1}]", causality=Fmi2Causality.input,
                     getter=lambda i=i: self.q[i], setter=lambda v, i=i: self._set_q(i, v))
            )
        for i in range(4):
            self.register_variable(
                Real(f"health[{i + 1}]", causality=Fmi2Causality.input,
                     getter=lambda i=i: self.health[i], setter=lambda v, i=i: self._set_h(i, v))
            )
        for name in ["x", "y", "phi", "vx", "vy", "omega"]:
            self.register_variable(Real(name, causality=Fmi2Causality.output))

    def _set_q(self, i, v):
        self.q[i] = v

    def _set_h(self, i, v):
        self.health[i] = v

    def exit_initialization_mode(self):
        self.x, self.y = self.x0, self.y0
        self.vx = self.vy = 0.0

    def do_step(self, current_time, step_size):
        h = step_size / 10.0
        for _ in range(10):
            fx = fy = 0.0
            for i in range(4):
                ki = self.k * self.health[i]
                fx += ki * (self.q[i] - self.x)
                fy += ki * (self.q[4 + i] - self.y)
            ax = (fx - self.c * self.vx) / self.m
            ay = (fy - self.c * self.vy) / self.m
            self.x += h * self.vx
            self.y += h * self.vy
            self.vx += h * ax
            self.vy += h * ay
        return True
