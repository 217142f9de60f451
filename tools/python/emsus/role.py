"""The controller role of one corner, in Python, on the bus (the Rust one is
`processes/roles/src/controller.rs`; the protocol is `emsus_types::protocol` and `emsus_bus::link`).

    python -m emsus.role ROLE.json [--run-id HEX]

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
import gc
import json
import math
import operator
import os
import sys
import time
import traceback

from . import layout as L
from .faults import CornerFaults
from .policy import Driver
from .user import ControllerError, Corner, load, reset

#: How often a role waiting for the start or the finish looks at the control topic (s): the
#: binding's subscriber has no timed receive, so this role polls (the Rust ones wait on an event).
CONTROL_POLL_S = 0.001


class RoleFailure(Exception):
    """The role cannot go on: a timeout, a refusal, a bus error."""


def log(message):
    print(f"{time.strftime('%H:%M:%S')} {message}", file=sys.stderr, flush=True)


class Bus:
    """The role's ports on the run's bus."""

    def __init__(self, cfg, iox):
        self.iox = iox
        self.cfg = cfg
        # The protocol's names and numbers, as the Rust definitions give them.
        p = cfg["layout"]["protocol"]
        self.protocol = p
        services = {key: s["name"] for key, s in p["services"].items()}
        self.run_id = cfg["run_id"]
        corner = cfg["corner"]
        self.node_name = f"controller-{corner}"
        config = iox.config.default()
        config.global_cfg.prefix = iox.FileName.new(cfg["prefix"])
        config.global_cfg.root_path = iox.Path.new(cfg["iceoryx_root"])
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
        self.status = self._publisher(services["status"], L.RoleStatus, notify=True)
        control = self._service(services["control"], L.Control).subscriber_builder()
        self.control = control.buffer_size(p["buffers"]["control"]).create()
        command_name = services["current_command"].replace("{corner}", corner)
        self.commands = self._publisher(command_name, L.CurrentCommand, notify=may_block)
        plant = self._service(services["plant_state"], L.PlantState)
        self.plant = (
            plant.subscriber_builder()
            .buffer_size(p["buffers"]["step"])
            .name(iox.PortName.new(p["expendable_port"]))
            .create()
        )
        self.listener = None
        if may_block:
            self.listener = self._event(services["plant_state"]).listener_builder().create()
        self.liveness_slice_s = p["waits"]["liveness_slice_s"]
        self.hybrid_yield_s = p["waits"]["hybrid_yield_s"]
        self.states = p["role_states"]
        self.commands_codes = p["control_commands"]
        board = (
            self.node.service_builder(iox.ServiceName.new(p["progress_prefix"] + self.node_name))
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
            if got == self.commands_codes["refuse"]:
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
                if details is not None and details.name.as_str() == "plant":
                    return True
        return False

    def fast_ports(self):
        """The hot path's calls, bound once: the binding's own loan, write and send (the
        extension's methods under the wrappers, which check the type on every call), and one
        `struct` read of a whole plant state."""
        _, publisher, notifier = self.commands
        self._loan = getattr(publisher, "__loan_uninit")
        self._notify = notifier.notify if notifier is not None else None
        self._board_ptr = getattr(self.board, "__get_data_ptr")
        self._board_update = getattr(self.board, "__update_data_ptr")
        self._unpack, index, doubles = L.unpacker(L.PlantState)
        self._doubles = operator.itemgetter(*doubles)
        self._state_bytes = ctypes.c_char * ctypes.sizeof(L.PlantState)
        self._index = index
        self._run = index["run_id"]
        self._step = index["step"]

    def every_corner(self):
        """Where the four corners' measurements are in a state's values (FL FR RL RR, four each)."""
        return tuple(
            self._index[f"corners[{i}].{n}"]
            for i in range(4)
            for n in ("body_acc_m_per_s2", "body_m_per_s", "deflection_m", "deflection_m_per_s")
        )

    def send_command(self, cmd, addr, size):
        u = self._loan()
        ctypes.memmove(u.payload_ptr, addr, size)
        getattr(u, "__assume_init")().send()
        if self._notify is not None:
            self._notify()

    def board_done(self, done, addr, size, align):
        ctypes.memmove(self._board_ptr(size, align), addr, size)
        self._board_update()

    def next_state(self, k, timeout_s):
        """The plant state of step k, or the first later one, as the tuple of its scalar fields;
        None once the plant is gone. Older steps, samples of another run and samples with a value
        that is not finite are counted as rejected and dropped."""
        receive = self.plant.receive
        run_id = self.run_id
        wait = self.wait
        unpack = self._unpack.unpack_from
        view = self._state_bytes.from_address
        doubles = self._doubles
        isfinite = math.isfinite
        start = None
        while True:
            sample = receive()
            if sample is not None:
                v = unpack(view(sample.payload_ptr))
                del sample
                # Finite iff the sum is (a sum of finite values overflows only near 1e308).
                if v[0] == run_id and v[1] >= k and isfinite(sum(doubles(v))):
                    return v
                self.rejected += 1
                continue
            now = time.monotonic()
            if start is None:
                start = last_look = now
            waited = now - start
            if now - last_look >= self.liveness_slice_s:
                last_look = now
                if not self.plant_alive():
                    return None
            if waited >= timeout_s:
                raise RoleFailure(f"no plant state for step {k} within {timeout_s * 1000:.0f} ms")
            if wait == "spin":
                continue
            if wait == "yield" or (wait == "hybrid" and waited < self.hybrid_yield_s):
                os.sched_yield()
            else:
                self.listener.timed_wait(self.iox.Duration.from_millis(5))


def run(cfg, iox):
    L.check(cfg["layout"])
    corner_name = cfg["corner"]
    i = cfg["layout"]["protocol"]["corners"].index(corner_name)
    limit = cfg["max_current_a"]
    dt = cfg["dt_s"]
    user = load(cfg["script"], cfg.get("class"))
    reset(user, cfg.get("params", {}), Corner(corner_name, dt, cfg["force_constant_n_per_a"], limit))
    faults = CornerFaults(cfg.get("faults", []), i, limit, cfg["layout"]["protocol"]["drop_hash"])
    bus = Bus(cfg, iox)
    bus.fast_ports()
    # The corner's faults and the checks of what it returns, as in process and in replay.
    driver = Driver(user, i, limit, dt, faults)
    what = "act()" if driver.car else "step()"
    every = bus.every_corner()
    out = L.CurrentCommand(run_id=bus.run_id, corner=i)
    out_addr, out_size = ctypes.addressof(out), ctypes.sizeof(out)
    done = L.StepsDone(run_id=bus.run_id)
    done_addr, done_size, done_align = ctypes.addressof(done), ctypes.sizeof(done), ctypes.alignment(done)
    # Everything made so far lives to the end: the cyclic collector need not look at it again.
    gc.freeze()
    log(f"controller {corner_name}: {cfg['script']} ready, {cfg['steps']} steps")
    bus.send_status(bus.states["ready"])
    bus.wait_for(bus.commands_codes["start"])
    steps = cfg["steps"]
    timeout_s = cfg["sample_timeout_ms"] / 1000.0
    k, last, answered, invalid = 0, None, 0, 0
    while k <= steps:
        v = bus.next_state(k, timeout_s)
        if v is None:
            log(f"step {k}: the plant finished while this controller was away")
            break
        step = v[1]
        if step > k:
            log(f"caught up after a stall: from step {k} to {step}")
        try:
            out.current_a = driver(step, [v[f] for f in every])
        except Exception:
            log(f"controller {corner_name}: {what} raised at step {step}:\n{traceback.format_exc().rstrip()}")
            sys.exit(3)
        if driver.invalid > invalid and driver.invalid <= 3:
            log(
                f"step {step}: {what} returned {driver.rejected!r}, not a finite current within "
                f"+-{limit} A: zero current"
            )
        invalid = driver.invalid
        out.step = step
        if faults.delays:
            delay = faults.delay_s(step)
            if delay:
                time.sleep(delay)
        bus.send_command(out, out_addr, out_size)
        done.steps = step + 1
        bus.board_done(done, done_addr, done_size, done_align)
        last = step
        answered += 1
        k = step + 1
    if invalid:
        log(f"controller {corner_name}: {invalid} steps returned an invalid current (zero current there)")
    bus.send_status(bus.states["done"], step=last or 0, handled=answered)
    bus.wait_for(bus.commands_codes["finish"])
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
    # The run id is there for `emsus clean`, which tells a run's live roles by their command line.
    if len(argv) not in (1, 3) or (len(argv) == 3 and argv[1] != "--run-id"):
        print("usage: python -m emsus.role ROLE.json [--run-id HEX]", file=sys.stderr)
        return 2
    with open(argv[0], encoding="utf-8") as f:
        cfg = json.load(f)
    follow_supervisor(cfg.get("supervisor_pid"))
    if cfg.get("cpu") is not None:
        # Pinned as the Rust controller of this corner would be (see the supervisor's CPU layout).
        os.sched_setaffinity(0, {cfg["cpu"]})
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
