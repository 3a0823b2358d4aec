#!/usr/bin/env python3
"""The paper's synergetic controller (eq. 27) as a foreign controller of the CLMR stack.

Run it in our controller's place:

    supervisor run --controller-cmd "target/wire-venv/bin/python controller/examples/python/sc_controller.py"

It is written from docs/WIRE.md alone: the run comes from the environment (CLMR_*), the
payloads are ctypes mirrors of the wire structs with the same iceoryx2 type names, and the
law does the float64 operations of controller/src/law.rs `sc` in the same order, so a
lockstep run's trace equals `tuner sim`'s. It applies the gain sets the supervisor hands over
(validated as the Rust controller validates them, answered with GainSetApplied or
GainSetRefused), waits in lockstep with the fuzzy scheduler for the set computed from the
previous state (CLMR_AWAIT_SCHEDULED_GAINS=1), answers the newest state in realtime, and on
the final state or SIGTERM sends its Stopped event and exits 0.

`sc_controller.py --print-layout` prints the ctypes layouts in the format of
wire::layout::layout_text, for the test that compares them with the Rust (without Python,
shared/wire/tests/copies.rs reads the structs and constants below from this file).
"""

import ctypes
import math
import os
import signal
import sys
import time
import tomllib

import iceoryx2 as iox2

c_u64, c_i64, c_u32, c_i32, c_f64, c_u8 = (
    ctypes.c_uint64,
    ctypes.c_int64,
    ctypes.c_uint32,
    ctypes.c_int32,
    ctypes.c_double,
    ctypes.c_uint8,
)


# --- The wire payloads (docs/WIRE.md, "Payloads") -------------------------------------------


class StateSample(ctypes.Structure):
    _fields_ = [
        ("seq", c_u64),
        ("step", c_u64),
        ("t_s", c_f64),
        ("q", c_f64 * 5),
        ("v", c_f64 * 2),
        ("sensed_v", c_f64 * 2),
        ("d", c_f64 * 2),
        ("publish_ns", c_u64),
        ("wake_lateness_ns", c_i64),
        ("missed_cycles", c_u32),
        ("failsafe", c_u32),
        ("flags", c_u32),
    ]
    FLAG_FINAL = 1 << 0

    @staticmethod
    def type_name():
        return "clmr::wire::StateSample::v2"


class TorqueSample(ctypes.Structure):
    _fields_ = [
        ("seq", c_u64),
        ("state_seq", c_u64),
        ("tau", c_f64 * 2),
        ("sigma", c_f64 * 2),
        ("e", c_f64 * 2),
        ("gains", c_f64 * 4),
        ("gain_set_id", c_u64),
        ("state_publish_ns", c_u64),
        ("receive_ns", c_u64),
        ("publish_ns", c_u64),
        ("compute_ns", c_u64),
    ]

    @staticmethod
    def type_name():
        return "clmr::wire::TorqueSample::v1"


class GainSample(ctypes.Structure):
    _fields_ = [
        ("id", c_u64),
        ("gains", c_f64 * 4),
        ("bumpless", c_u32),
        ("source", c_u32),
        ("publish_ns", c_u64),
        ("state_seq", c_u64),
    ]
    NOT_FROM_STATE = (1 << 64) - 1

    @staticmethod
    def type_name():
        return "clmr::wire::GainSample::v1"


EVENT_TEXT_LEN = 96


class EventSample(ctypes.Structure):
    _fields_ = [
        ("seq", c_u64),
        ("kind", c_u32),
        ("code", c_i32),
        ("t_s", c_f64),
        ("publish_ns", c_u64),
        ("values", c_f64 * 4),
        ("text", c_u8 * EVENT_TEXT_LEN),
    ]

    @staticmethod
    def type_name():
        return "clmr::wire::EventSample::v1"


# EventKind discriminants and the controller's role code (docs/WIRE.md, "Events").
CONTROLLER_READY, STARTED, STOPPED = 2, 10, 11
GAIN_SET_APPLIED, GAIN_SET_REFUSED, DIVERGED = 30, 31, 41
ROLE_CONTROLLER = 1
# GainSetRefused reasons.
NOT_FINITE, NOT_POSITIVE, BELOW_HALF_PERIOD = 0, 1, 2


def print_layout():
    """The layouts as wire::layout::layout_text prints them."""
    names = {c_u64: "u64", c_i64: "i64", c_u32: "u32", c_i32: "i32", c_f64: "f64", c_u8: "u8"}
    for t in (StateSample, TorqueSample, GainSample, EventSample):
        print(f"{t.type_name()} {ctypes.sizeof(t)} {ctypes.alignment(t)}")
        for name, ty in t._fields_:
            if hasattr(ty, "_length_"):
                text = f"{names[ty._type_]}[{ty._length_}]"
            else:
                text = names[ty]
            print(f"  {name} {getattr(t, name).offset} {text}")


# --- The law: controller/src/law.rs `sc`, operation for operation ---------------------------


def signal_value(s, t):
    if s["kind"] == "constant":
        return s["value"]
    return s.get("offset", 0.0) + s["amplitude"] * math.cos(s["omega"] * t + s.get("phase", 0.0))


def signal_derivative(s, t):
    if s["kind"] == "constant":
        return 0.0
    return -s["amplitude"] * s["omega"] * math.sin(s["omega"] * t + s.get("phase", 0.0))


class Model:
    """M, V_m and N of eq. 13 (plant/src/model.rs `ModelConstants`, `Dynamics`)."""

    def __init__(self, plant):
        d, a = plant["wheelbase"], plant["wheel_radius"]
        iw = plant["inertia_wheel"]
        self.m11 = plant["mass"] + 8.0 * iw / (a * a)
        self.body_over_d2 = plant["inertia_body"] / (d * d)
        self.wheel2_over_d = 2.0 * iw / d
        self.wheel2 = 2.0 * iw
        self.n1 = 1.0 + 1.0 / a

    def torque_for(self, psi, psi_dot, accel, v):
        """τ = N⁻¹(M·accel + V_m·V) at steering angle ψ and rate ψ̇."""
        sin, cos = math.sin(psi), math.cos(psi)
        sec = 1.0 / cos
        tan = sin * sec
        sec2 = sec * sec
        m12 = self.wheel2_over_d * tan
        m00 = self.m11 + self.body_over_d2 * tan * tan
        m11 = self.wheel2
        c00 = self.body_over_d2 * tan * sec2 * psi_dot
        c10 = self.wheel2_over_d * sec2 * psi_dot
        n0 = self.n1 + sin * sin
        ma0 = m00 * accel[0] + m12 * accel[1]
        ma1 = m12 * accel[0] + m11 * accel[1]
        cv0 = c00 * v[0] + 0.0 * v[1]
        cv1 = c10 * v[0] + 0.0 * v[1]
        return [(ma0 + cv0) / n0, (ma1 + cv1) / 1.0]


def gain_refusal(gains, dt):
    """None, or (field, reason, value, h) as contract::gains::validate_gains for `sc`."""
    for field, value in enumerate(gains):
        if not math.isfinite(value):
            return (field, NOT_FINITE, value, 0.0)
        if value <= 0.0:
            return (field, NOT_POSITIVE, value, 0.0)
    half = 0.5 * dt
    for field, value in enumerate(gains):
        if value < half:
            return (field, BELOW_HALF_PERIOD, value, dt)
    return None


class SynergeticController:
    """controller::Controller for LawKind::Sc: σ = k∘e + I (eq. 19), τ by eq. 27."""

    def __init__(self, scenario, gains):
        self.dt = scenario["dt_s"]
        self.ref_v = scenario["reference"]["v"]
        self.ref_psi_dot = scenario["reference"]["psi_dot"]
        self.model = Model(scenario["plant"])
        self.gains = list(gains)
        self.integral = [0.0, 0.0]
        self.pending_bumpless = None
        self.previous = None

    def set_gains(self, gains, bumpless):
        refusal = gain_refusal(gains, self.dt)
        if refusal is not None:
            return refusal
        if bumpless:
            old = self.pending_bumpless if self.pending_bumpless is not None else self.gains[:2]
            self.pending_bumpless = old
        self.gains = list(gains)
        return None

    def compute(self, step, q, v):
        """(τ, σ, e) for the state at step k."""
        t = float(step) * self.dt
        v_d = [signal_value(self.ref_v, t), signal_value(self.ref_psi_dot, t)]
        e = [v_d[0] - v[0], v_d[1] - v[1]]
        k = self.gains[:2]
        tt = self.gains[2:]
        if self.previous is not None:
            step0, e0 = self.previous
            h = float(max(step - step0, 0)) * self.dt
            self.integral[0] += h * e0[0]
            self.integral[1] += h * e0[1]
        if self.pending_bumpless is not None:
            k_old = self.pending_bumpless
            self.pending_bumpless = None
            self.integral[0] += (k_old[0] - k[0]) * e[0]
            self.integral[1] += (k_old[1] - k[1]) * e[1]
        sigma = [k[0] * e[0] + self.integral[0], k[1] * e[1] + self.integral[1]]
        v_d_dot = [signal_derivative(self.ref_v, t), signal_derivative(self.ref_psi_dot, t)]
        accel = [
            e[0] / k[0] + sigma[0] / (k[0] * tt[0]) + v_d_dot[0],
            e[1] / k[1] + sigma[1] / (k[1] * tt[1]) + v_d_dot[1],
        ]
        tau = self.model.torque_for(q[3], v[1], accel, v)
        self.previous = (step, e)
        return tau, sigma, e


# --- The ports (docs/WIRE.md, "Services" and "Start-up handshake") --------------------------


def monotonic_ns():
    return time.clock_gettime_ns(time.CLOCK_MONOTONIC)


# shared/ipc/src/qos.rs: (history, buffer, max publishers); the rest is common.
QOS = {
    "state": (0, 1024, 2),
    "torque": (0, 1024, 4),
    "gains": (1, 256, 2),
    "events": (8, 256, 8),
}


class Ports:
    """The controller's ports, every one named `controller` (CLMR_PORT_NAME)."""

    def __init__(self, env):
        config = iox2.config.default()
        config.global_cfg.prefix = iox2.FileName.new(env["CLMR_IOX2_PREFIX"])
        self.node = (
            iox2.NodeBuilder.new()
            .name(iox2.NodeName.new("clmr-controller"))
            .config(config)
            .signal_handling_mode(iox2.SignalHandlingMode.Disabled)
            .create(iox2.ServiceType.Ipc)
        )
        self.port = iox2.PortName.new(env["CLMR_PORT_NAME"])
        names = {t: env[f"CLMR_SERVICE_{t.upper()}"] for t in QOS}
        # Readers first, each listener before its subscriber: once the plant sees our
        # subscribers (the handshake), every state and its wake-up reach us.
        self.state_listener, self.state = self.reader(names["state"], StateSample, "state")
        self.gains_listener, self.gains = self.reader(names["gains"], GainSample, "gains")
        self.torque, self.torque_notifier = self.writer(names["torque"], TorqueSample, "torque")
        self.events, self.events_notifier = self.writer(names["events"], EventSample, "events")
        self.torque_seq = 0
        self.events_seq = 0

    def services(self, name, payload, topic):
        history, buffer, publishers = QOS[topic]
        service_name = iox2.ServiceName.new(name)
        pubsub = (
            self.node.service_builder(service_name)
            .publish_subscribe(payload)
            .history_size(history)
            .subscriber_max_buffer_size(buffer)
            .subscriber_max_borrowed_samples(4)
            .enable_safe_overflow(True)
            .max_publishers(publishers)
            .max_subscribers(8)
            .max_nodes(16)
            .open_or_create()
        )
        event = (
            self.node.service_builder(service_name)
            .event()
            .max_listeners(8)
            .max_notifiers(8)
            .max_nodes(16)
            .open_or_create()
        )
        return pubsub, event

    def reader(self, name, payload, topic):
        pubsub, event = self.services(name, payload, topic)
        listener = event.listener_builder().name(self.port).create()
        subscriber = pubsub.subscriber_builder().name(self.port).create()
        return listener, subscriber

    def writer(self, name, payload, topic):
        pubsub, event = self.services(name, payload, topic)
        notifier = event.notifier_builder().name(self.port).create()
        publisher = (
            pubsub.publisher_builder()
            .name(self.port)
            .max_loaned_samples(2)
            .backpressure_strategy(iox2.BackpressureStrategy.DiscardData)
            .create()
        )
        return publisher, notifier

    @staticmethod
    def take_all(subscriber, payload):
        """Every queued sample, copied out of shared memory, oldest first."""
        out = []
        while True:
            sample = subscriber.receive()
            if sample is None:
                return out
            value = payload()
            ctypes.memmove(ctypes.byref(value), sample.payload_ptr, ctypes.sizeof(payload))
            sample.delete()
            out.append(value)

    def send_torque(self, torque):
        torque.seq = self.torque_seq
        torque.publish_ns = monotonic_ns()
        self.torque.loan_uninit().write_payload(torque).send()
        self.torque_seq += 1
        self.torque_notifier.notify()

    def send_event(self, kind, code, values, t_s, text):
        event = EventSample(kind=kind, code=code, t_s=t_s)
        for i, v in enumerate(values):
            event.values[i] = v
        data = text.encode("utf-8")[:EVENT_TEXT_LEN]
        # Cut on a character boundary, as the Rust side does.
        data = data.decode("utf-8", "ignore").encode("utf-8")
        ctypes.memmove(event.text, data, len(data))
        event.seq = self.events_seq
        event.publish_ns = monotonic_ns()
        self.events.loan_uninit().write_payload(event).send()
        self.events_seq += 1
        self.events_notifier.notify()

    def close(self):
        for port in (
            self.events,
            self.events_notifier,
            self.torque,
            self.torque_notifier,
            self.gains,
            self.gains_listener,
            self.state,
            self.state_listener,
        ):
            port.delete()


def id_code(gain_set_id):
    """A gain-set id's low 32 bits as the i32 `code` of its event."""
    c = gain_set_id & 0xFFFFFFFF
    return c - (1 << 32) if c >= (1 << 31) else c


def finite_for_the_wire(value):
    if math.isfinite(value):
        return value
    return 0.0 if math.isnan(value) else math.copysign(1.0, value)


# --- The loop: controller/process/src/lib.rs `ControllerLoop` ------------------------------

SCHEDULED_GAINS_TIMEOUT_NS = 2_000_000_000
TERMINATION = {"requested": False}


def on_sigterm(_signum, _frame):
    TERMINATION["requested"] = True


class ControllerLoop:
    def __init__(self, ports, controller, await_scheduled):
        self.ports = ports
        self.controller = controller
        self.await_scheduled = await_scheduled
        self.gain_set_id = 0
        self.deferred = None
        self.reported_non_finite = False

    def run(self):
        """Answers states until the final one; returns (answered, unanswered)."""
        answered = unanswered = 0
        last_state_seq = None
        while True:
            if TERMINATION["requested"]:
                return answered, unanswered
            self.ports.state_listener.try_wait()
            states = Ports.take_all(self.ports.state, StateSample)
            if not states:
                self.wait(self.ports.state_listener, 100)
                continue
            # Realtime: only the newest state matters; lockstep sends one at a time.
            state = states[-1]
            receive_ns = monotonic_ns()
            # From the sequence: a state the queue dropped is as unanswered as a superseded one.
            if last_state_seq is not None:
                unanswered += max(0, state.seq - last_state_seq - 1)
            if state.flags & StateSample.FLAG_FINAL:
                return answered, unanswered
            self.start_cycle(state.seq, last_state_seq, state.t_s)
            last_state_seq = state.seq
            self.answer(state, receive_ns)
            answered += 1

    @staticmethod
    def wait(listener, ms):
        try:
            listener.timed_wait(iox2.Duration.from_millis(ms))
        except iox2.ListenerWaitError:
            pass  # a signal: the loop re-checks termination

    def start_cycle(self, seq, previous, t_s):
        """The newest applicable gain set wins; a set computed from state `seq` itself waits
        for the next cycle; in lockstep with the scheduler, the set from the previous state must
        be in first."""
        inbox = {"ready": None, "future": None}

        def sort(g):
            if g.state_seq == GainSample.NOT_FROM_STATE or g.state_seq < seq:
                inbox["ready"] = g
            else:
                inbox["future"] = g

        def has_set_from(state_seq):
            g = inbox["ready"]
            return g is not None and g.state_seq in (state_seq, GainSample.NOT_FROM_STATE)

        if self.deferred is not None:
            sort(self.deferred)
            self.deferred = None
        if self.ports.gains.has_samples():
            self.ports.gains_listener.try_wait()
            for g in Ports.take_all(self.ports.gains, GainSample):
                sort(g)
        if self.await_scheduled and previous is not None:
            deadline = monotonic_ns() + SCHEDULED_GAINS_TIMEOUT_NS
            while (
                not has_set_from(previous)
                and monotonic_ns() < deadline
                and not TERMINATION["requested"]
            ):
                self.wait(self.ports.gains_listener, 20)
                for g in Ports.take_all(self.ports.gains, GainSample):
                    sort(g)
        self.deferred = inbox["future"]
        if inbox["ready"] is not None:
            self.apply(inbox["ready"], t_s)

    def apply(self, sample, t_s):
        gains = list(sample.gains)
        refusal = self.controller.set_gains(gains, sample.bumpless != 0)
        if refusal is None:
            self.gain_set_id = sample.id
            # The fuzzy scheduler sends a set every cycle: only handovers are announced.
            if sample.state_seq == GainSample.NOT_FROM_STATE:
                self.ports.send_event(
                    GAIN_SET_APPLIED, id_code(sample.id), gains, t_s,
                    f"gain set {sample.id} applied",
                )
        else:
            field, reason, value, h = refusal
            name = ("k1", "k2", "t1", "t2")[field]
            self.ports.send_event(
                GAIN_SET_REFUSED, id_code(sample.id),
                [float(field), float(reason), finite_for_the_wire(value), h], t_s,
                f"gain set {sample.id} refused: {name}: is {value}",
            )

    def answer(self, state, receive_ns):
        tau, sigma, e = self.controller.compute(state.step, state.q, state.sensed_v)
        compute_ns = monotonic_ns() - receive_ns
        if not all(math.isfinite(x) for x in (*tau, *sigma)):
            # NaN never reaches the actuator: no answer, the plant holds and then brakes.
            if not self.reported_non_finite:
                self.reported_non_finite = True
                self.ports.send_event(
                    DIVERGED, ROLE_CONTROLLER, [0.0] * 4, state.t_s,
                    f"law sc produced a non-finite torque at step {state.step}",
                )
            return
        torque = TorqueSample(
            state_seq=state.seq,
            gain_set_id=self.gain_set_id,
            state_publish_ns=state.publish_ns,
            receive_ns=receive_ns,
            compute_ns=compute_ns,
        )
        torque.tau[:] = tau
        torque.sigma[:] = sigma
        torque.e[:] = e
        torque.gains[:] = self.controller.gains
        self.ports.send_torque(torque)


def request_realtime(env):
    """SCHED_FIFO, affinity and mlockall as the Rust controller asks for them with --rt."""
    granted = {"fifo": False, "cpu": None, "mlockall": False}
    priority = int(env.get("CLMR_RT_PRIORITY", "70"))
    cpu = env.get("CLMR_CPU", "")
    if cpu:
        try:
            os.sched_setaffinity(0, {int(cpu)})
            granted["cpu"] = int(cpu)
        except OSError:
            pass
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(priority))
        granted["fifo"] = True
    except OSError:
        pass
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        granted["mlockall"] = libc.mlockall(1 | 2) == 0  # MCL_CURRENT | MCL_FUTURE
    except OSError:
        pass
    return (
        f"controller rt: fifo={str(granted['fifo']).lower()} prio={priority} "
        f"cpu={[granted['cpu']] if granted['cpu'] is not None else None} mlockall={str(granted['mlockall']).lower()} (python)"
    )


def main():
    if sys.argv[1:] == ["--print-layout"]:
        print_layout()
        return 0
    env = os.environ
    missing = [n for n in ("CLMR_RUN_ID", "CLMR_IOX2_PREFIX", "CLMR_SCENARIO") if n not in env]
    if missing:
        print(f"sc_controller.py: {', '.join(missing)} not set: start me with "
              "`supervisor run --controller-cmd ...`", file=sys.stderr)
        return 2
    law = env.get("CLMR_LAW", "sc")
    if law != "sc":
        print(f"sc_controller.py: CLMR_LAW: {law!r}: this example implements sc only",
              file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, on_sigterm)
    signal.signal(signal.SIGINT, on_sigterm)
    iox2.set_log_level_from_env_or(iox2.LogLevel.Error)
    with open(env["CLMR_SCENARIO"], "rb") as f:
        scenario = tomllib.load(f)
    gains = [float(x) for x in env["CLMR_GAINS"].split(",")]
    refusal = gain_refusal(gains, scenario["dt_s"])
    if refusal is not None:
        print(f"sc_controller.py: CLMR_GAINS: {('k1', 'k2', 't1', 't2')[refusal[0]]} "
              f"= {refusal[2]} is refused", file=sys.stderr)
        return 2
    controller = SynergeticController(scenario, gains)
    ports = Ports(env)
    ports.send_event(CONTROLLER_READY, ROLE_CONTROLLER, [0.0] * 4, 0.0,
                     f"controller ready (pid {os.getpid()}, python)")
    if env.get("CLMR_RT") == "1":
        ports.send_event(STARTED, ROLE_CONTROLLER, [0.0] * 4, 0.0, request_realtime(env))
    loop = ControllerLoop(ports, controller, env.get("CLMR_AWAIT_SCHEDULED_GAINS") == "1")
    sent_before = ports.torque_seq + ports.events_seq
    answered, unanswered = loop.run()
    sent = ports.torque_seq + ports.events_seq - sent_before
    # CPython allocates per object: this loop does not count its allocations and reports 0.
    ports.send_event(STOPPED, ROLE_CONTROLLER,
                     [0.0, float(sent), float(answered), float(unanswered)], 0.0,
                     "controller stopped (python)")
    ports.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
