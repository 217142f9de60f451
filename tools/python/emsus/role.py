"""The controller role of one corner, in Python, on the bus (the Rust one is
`processes/controller/src/role.rs`; the protocol is `emsus_bus::protocol` and `link`).

    python -m emsus.role ROLE.json

ROLE.json is written by the supervisor (`RUN_DIR/roles/controller-FL.json`): the run's id and
iceoryx2 prefix, the corner, the timeouts, the scenario's fingerprint, the user's script, class
and params, the corner's faults and the bus layouts (`emsus layout --json`). The role:
1. checks its ctypes structures against the layouts (refuses to start on a difference);
2. loads the user's controller and calls its `reset`;
3. opens its ports: status and control (the handshake), the plant state (an expendable
   subscriber: the bus does not wait for a stalled controller), its command topic and its
   progress board;
4. reports ready and waits for the start (a refusal ends it with the supervisor's reason);
5. for each step k: takes the plant state of step k (or a later one after a stall; older ones
   and samples of another run are counted as rejected), hands the corner's measurement to
   `step`, and sends the command of that step; a return that is not a finite number within the
   current limit is sent as NaN, which the actuator turns into zero current (counted);
6. reports done and waits for the finish, so that nothing it sent disappears before it is read.

An exception in the user's `step` ends the process with the traceback on stderr (the run's
`logs/controller-FL.log`): the actuator finds the controller dead and its corner goes passive.
"""

import ctypes
import json
import math
import os
import sys
import time
import traceback

from . import layout as L
from .faults import CornerFaults
from .user import ControllerError, Corner, Measurement, command, load, reset

CORNERS = ("FL", "FR", "RL", "RR")
#: How long a sample may be late before the role asks whether the plant's node lives (s).
LIVENESS_SLICE_S = 0.005
#: How often a role waiting for the start or the finish looks at the control topic (s).
CONTROL_POLL_S = 0.001
#: How long the hybrid strategy yields before it blocks (s).
HYBRID_YIELD_S = 200e-6


class RoleFailure(Exception):
    """The role cannot go on: a timeout, a refusal, a bus error."""


def log(message):
    print(f"{time.strftime('%H:%M:%S')} {message}", file=sys.stderr, flush=True)


class Bus:
    """The role's ports on the run's bus."""

    def __init__(self, cfg, iox):
        self.iox = iox
        self.cfg = cfg
        self.run_id = cfg["run_id"]
        corner = cfg["corner"]
        self.node_name = f"controller-{corner}"
        config = iox.config.default()
        config.global_cfg.prefix = iox.FileName.new(cfg["prefix"])
        self.config = config
        self.node = (
            iox.NodeBuilder.new()
            .name(iox.NodeName.new(self.node_name))
            .config(config)
            .signal_handling_mode(iox.SignalHandlingMode.Disabled)
            .create(iox.ServiceType.Ipc)
        )
        may_block = cfg["wait"] in ("block", "hybrid")
        self.wait = cfg["wait"]
        self.status = self._publisher("emsus/status", L.RoleStatus, notify=True)
        self.control = self._service("emsus/control", L.Control).subscriber_builder().buffer_size(16).create()
        self.commands = self._publisher(f"emsus/current-command/{corner}", L.CurrentCommand, notify=may_block)
        plant = self._service("emsus/plant-state", L.PlantState)
        self.plant = (
            plant.subscriber_builder()
            .buffer_size(4)
            .name(iox.PortName.new("expendable"))
            .create()
        )
        self.listener = None
        if may_block:
            self.listener = self._event("emsus/plant-state").listener_builder().create()
        board = (
            self.node.service_builder(iox.ServiceName.new(f"emsus/progress/{self.node_name}"))
            .blackboard_opener(ctypes.c_uint64)
            .open()
        )
        self.board_writer = board.writer_builder().create()
        self.board = self.board_writer.entry(ctypes.c_uint64(0), L.StepsDone)
        self._board = board
        self.rejected = 0

    def _service(self, name, t):
        return self.node.service_builder(self.iox.ServiceName.new(name)).publish_subscribe(t).open()

    def _event(self, name):
        return self.node.service_builder(self.iox.ServiceName.new(name)).event().open()

    def _publisher(self, name, t, notify):
        service = self._service(name, t)
        publisher = (
            service.publisher_builder()
            .backpressure_strategy(self.iox.BackpressureStrategy.RetryUntilDelivered)
            .create()
        )
        notifier = self._event(name).notifier_builder().create() if notify else None
        return (service, publisher, notifier)

    @staticmethod
    def send(port, sample):
        _, publisher, notifier = port
        publisher.send_copy(sample)
        if notifier is not None:
            notifier.notify()

    def send_status(self, state, step=0, handled=0):
        s = L.RoleStatus(
            run_id=self.run_id,
            step=step,
            role=self.cfg["role_code"],
            state=state,
            rejected=self.rejected,
            handled=handled,
            scenario_hash=self.cfg["scenario_hash"],
            version=self.cfg["version"],
        )
        self.send(self.status, s)

    def wait_for(self, command):
        """Waits for the supervisor's `command`; a refusal is a `RoleFailure` with its reason."""
        deadline = time.monotonic() + self.cfg["control_timeout_ms"] / 1000.0
        while True:
            sample = self.control.receive()
            if sample is None:
                if time.monotonic() >= deadline:
                    raise RoleFailure(f"no control command {command} from the supervisor in time")
                time.sleep(CONTROL_POLL_S)
                continue
            c = sample.payload().contents
            run_id, got, hash_, version = c.run_id, c.command, c.scenario_hash, c.version
            del sample
            if run_id != self.run_id:
                continue
            if got == L.REFUSE:
                raise RoleFailure(
                    f"the supervisor refused this role: it steps scenario {self.cfg['scenario_hash']:016x}, "
                    f"the run is scenario {hash_:016x} (emsus version code {version}); start the role "
                    "with the command the supervisor printed"
                )
            if got == command:
                return

    def plant_alive(self):
        """Whether the run's plant node lives (iceoryx2's dead-node detection)."""
        iox = self.iox
        try:
            states = iox.Node.list(iox.ServiceType.Ipc, self.config)
        except Exception as e:  # a failed listing says nothing: keep waiting
            log(f"cannot tell whether the plant lives: {e!r}")
            return True
        for state in states:
            if isinstance(state, iox.NodeState.Alive):
                details = state[0].details
                if details is not None and details.name.to_string() == "plant":
                    return True
        return False

    def next_state(self, k, timeout_s):
        """The plant state of step k, or the first later one; None once the plant is gone."""
        receive = self.plant.receive
        run_id = self.run_id
        wait = self.wait
        start = None
        polls = 0
        while True:
            sample = receive()
            if sample is not None:
                s = sample.payload().contents
                if s.run_id == run_id and s.step >= k and _finite(s):
                    state = L.PlantState.from_buffer_copy(s)
                    del s, sample
                    return state
                del s, sample
                self.rejected += 1
                continue
            polls += 1
            now = time.monotonic()
            if start is None:
                start = now
                last_look = now
            waited = now - start
            if now - last_look >= LIVENESS_SLICE_S:
                last_look = now
                if not self.plant_alive():
                    return None
            if waited >= timeout_s:
                raise RoleFailure(f"no plant state for step {k} within {timeout_s * 1000:.0f} ms")
            if wait == "spin":
                continue
            if wait == "yield" or (wait == "hybrid" and waited < HYBRID_YIELD_S):
                os.sched_yield()
            else:
                self.listener.timed_wait(self.iox.Duration.from_millis(5))


def _finite(s):
    values = [s.heave_acc_m_per_s2, s.pitch_acc_rad_per_s2, s.roll_acc_rad_per_s2, s.heave_m, s.pitch_rad, s.roll_rad]
    values += list(s.road_m)
    for c in s.corners:
        values += [c.deflection_m, c.deflection_m_per_s, c.body_acc_m_per_s2, c.body_m_per_s, c.tyre_load_n]
    return all(map(math.isfinite, values))


def run(cfg, iox):
    L.check(cfg["layout"])
    corner_name = cfg["corner"]
    i = CORNERS.index(corner_name)
    limit = cfg["max_current_a"]
    dt = cfg["dt_s"]
    user = load(cfg["script"], cfg.get("class"))
    reset(user, cfg.get("params", {}), Corner(corner_name, dt, cfg["force_constant_n_per_a"], limit))
    faults = CornerFaults(cfg.get("faults", []), i, limit)
    bus = Bus(cfg, iox)
    step_fn = user.step
    out = L.CurrentCommand(run_id=bus.run_id, corner=i)
    done = L.StepsDone(run_id=bus.run_id)
    log(f"controller {corner_name}: {cfg['script']} ready, {cfg['steps']} steps")
    bus.send_status(L.READY)
    bus.wait_for(L.START)
    steps = cfg["steps"]
    timeout_s = cfg["sample_timeout_ms"] / 1000.0
    k, last, answered, invalid = 0, None, 0, 0
    while k <= steps:
        state = bus.next_state(k, timeout_s)
        if state is None:
            log(f"step {k}: the plant finished while this controller was away")
            break
        step = state.step
        if step > k:
            log(f"caught up after a stall: from step {k} to {step}")
        gap = 1 if last is None else step - last
        c = state.corners[i]
        m = faults.measurement(
            step,
            Measurement(c.body_acc_m_per_s2, c.body_m_per_s, c.deflection_m, c.deflection_m_per_s),
        )
        try:
            value = step_fn(m, dt * gap)
        except Exception:
            log(f"controller {corner_name}: step() raised at step {step}:\n{traceback.format_exc().rstrip()}")
            sys.exit(3)
        current = command(value, limit)
        if current is None:
            invalid += 1
            if invalid <= 3:
                log(f"step {step}: step() returned {value!r}, not a finite current within +-{limit} A: zero current")
            current = math.nan
        out.step = step
        out.current_a = faults.command(step, current)
        delay = faults.delay_s(step)
        if delay:
            time.sleep(delay)
        Bus.send(bus.commands, out)
        done.steps = step + 1
        bus.board.update_with_copy(done)
        last = step
        answered += 1
        k = step + 1
    if invalid:
        log(f"controller {corner_name}: {invalid} steps returned an invalid current (zero current there)")
    bus.send_status(L.DONE, step=last or 0, handled=answered)
    bus.wait_for(L.FINISH)
    log(f"controller {corner_name}: done, {answered} steps, {bus.rejected} samples rejected")


def follow_supervisor(pid):
    """Ends this process with the supervisor that spawned it (PR_SET_PDEATHSIG, as the Rust
    roles do), and at once if it is already gone."""
    if not pid:
        return
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, 9, 0, 0, 0)  # PR_SET_PDEATHSIG, SIGKILL
    except (OSError, AttributeError) as e:
        log(f"cannot follow the supervisor: {e!r}")
    if os.getppid() != pid:
        log("the supervisor is gone")
        sys.exit(1)


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if len(argv) != 1:
        print("usage: python -m emsus.role ROLE.json", file=sys.stderr)
        return 2
    with open(argv[0], encoding="utf-8") as f:
        cfg = json.load(f)
    follow_supervisor(cfg.get("supervisor_pid"))
    try:
        import iceoryx2 as iox
    except ImportError as e:
        log(f"cannot import iceoryx2 ({e}); install iceoryx2==0.10.0 (tools/python-env.sh)")
        return 2
    iox.set_log_level_from_env_or(iox.LogLevel.Error)
    try:
        run(cfg, iox)
    except (L.LayoutMismatch, ControllerError, RoleFailure) as e:
        log(f"error: {e}")
        return 2 if not isinstance(e, RoleFailure) else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
