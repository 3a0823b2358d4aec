"""The run's own controller gone wrong: controller/examples/python/sc_controller.py, which
before each right answer sends four wrong ones from the same publisher: a NaN torque, an
answer to a state not yet sent, one to the previous state, and a sample repeating the last
seq. The plant must refuse each, count it by reason, and still take the right answer
(tests/tests/python_controller.rs)."""

import math
import os
import sys

sys.path.insert(
    0,
    os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "controller", "examples", "python"),
)
import sc_controller as sc  # noqa: E402


class MisbehavingLoop(sc.ControllerLoop):
    def answer(self, state, receive_ns):
        wrong = [(state.seq, (math.nan, 0.0)), (state.seq + 1, (1.0, 0.0))]
        if state.seq > 0:
            wrong.append((state.seq - 1, (1.0, 0.0)))
        for state_seq, tau in wrong:
            torque = sc.TorqueSample(state_seq=state_seq)
            torque.tau[:] = tau
            self.ports.send_torque(torque)
        repeated = sc.TorqueSample(state_seq=state.seq)
        repeated.tau[:] = (1.0, 0.0)
        self.ports.torque_seq -= 1  # the seq of the sample just sent, again
        self.ports.send_torque(repeated)
        super().answer(state, receive_ns)


if __name__ == "__main__":
    sc.ControllerLoop = MisbehavingLoop
    sys.exit(sc.main())
