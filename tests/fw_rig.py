"""A firmware test rig: the core on the host HAL on a fake 1 ms clock; the PC is ``send``."""

from losavoid.robot import protocol as proto
from losavoid_fw import core, hal_host, sabertooth

KEY = b"0123456789abcdef0123456789abcdef"
BRAKE_TAIL_MS = 40  # the wheels' lag behind the ramped setpoint, braked out by the PID


def core_floats(fw):
    """The core's own floats now: duties (left, right), twist setpoint, wheel speeds."""
    return (*fw.duty, fw.lin.v, fw.ang.v, fw.speed[0], fw.speed[1])


class Rig:
    """Firmware + simulated Sabertooth and motors on a fake 1 ms clock; the PC is ``send``.

    ``wiring`` is how the simulated robot is really wired (``hal_host.HostHal``); ``fw`` a
    firmware package (``losavoid_fw`` or its float32 copy) whose core and driver encoder run.
    """

    def __init__(
        self, mode="simplified", key=KEY, wiring=None, fw=None, tau=0.08, v_free=None, **fw_kw
    ):
        fw_core = core if fw is None else fw.core
        fw_driver = sabertooth if fw is None else fw.sabertooth
        self.clock = hal_host.FakeClock()
        self.link = hal_host.MemoryLink()
        self.fw = fw_core.Firmware(key=key, **fw_kw)
        self.hal = hal_host.HostHal(
            self.link,
            self.fw.robot,
            mode=mode,
            clock=self.clock,
            wiring=wiring,
            tau=tau,
            v_free=v_free,
        )
        timeout = self.fw.watchdog["driver_timeout_ms"]
        self.loop = fw_core.Loop(
            self.fw, self.hal, fw_driver.make({"mode": mode, "address": 128}, timeout)
        )
        self.tx = proto.Sender(key, robot=self.fw.robot_id, session=self.fw.session)
        self.telem = proto.Receiver(key, robot=self.fw.robot_id)
        self.duties = []  # what the simulated driver applies (quantized by its bytes)
        self.states = []
        self.trace = []  # the core's own floats: duties, twist setpoint, wheel speeds
        self.after_poll = None  # called with the time after every poll (a shadow core)

    def send(self, message):
        self.link.inbox += self.tx.encode(message, self.clock())

    def run(self, ms, every=None, message=None):
        """Run ``ms`` ms; send ``message`` every ``every`` ms if given. Returns wheel speeds."""
        speeds = []
        for t in range(ms):
            if every and t % every == 0:
                self.send(message)
            self.loop.poll(self.clock())
            if self.after_poll is not None:
                self.after_poll(self.clock())
            speeds.append(self.hal.step_plant(0.001))
            self.duties.append(self.hal.driver_port.output())
            self.states.append((self.fw.state, self.fw.fault))
            self.trace.append(core_floats(self.fw))
            self.clock.advance(1)
        return speeds

    def telemetry(self):
        frames = self.telem.feed(bytes(self.link.outbox))
        self.link.outbox.clear()
        return [f.message for f in frames]
