"""RP2040 (Raspberry Pi Pico) HAL, MicroPython ``machine`` and ``rp2`` API. Pin numbers are GPn.

======================  ======  =============================================================
signal                  pin     notes
======================  ======  =============================================================
link UART0 TX           GP0     to the XBee's DIN (3.3 V logic)
link UART0 RX           GP1     from the XBee's DOUT
driver UART1 TX         GP4     to the Sabertooth's S1 (one-way; the driver never answers)
left encoder A, B       GP10,11 quadrature, 3.3 V (level-shift 5 V encoders), pulled up
right encoder A, B      GP12,13 (B must be A + 1: the PIO reads both in one instruction)
kill input              GP14    pulled up; a normally-closed switch to GND. Open (pressed) or
                                a cut wire reads 1: kill, duty 0 (``config.KILL``)
safe-boot               GP15    held to GND at reset: main.py does not start the loop
======================  ======  =============================================================

Quadrature (x4 counting) is decoded by default in the PIO (``PioQuadrature``): one state
machine per encoder samples both lines every few system clock cycles (some 10 M samples/s at
125 MHz) and keeps the count in its X register, so high-resolution encoders lose no edge and
the CPU does nothing per edge. ``Quadrature`` is the pin-interrupt decoder (some 20-50 k
edges/s under MicroPython before it falls behind), kept for boards whose pins the PIO cannot
use. Neither can run off a board: the tests check the PIO program's decode table against the
interrupt decoder's (``tests/test_firmware_hal.py``), not its timing. Check on the board with
``hal_check.report(Board())`` and by turning each wheel by hand (docs/robot.md, bring-up).
"""

# ruff: noqa: F821  (the PIO program's names: jmp, mov, x, isr, ... come from rp2.asm_pio)
import machine
import micropython
import rp2
from machine import UART, WDT, Pin

micropython.alloc_emergency_exception_buf(100)

LINK_UART = 0
LINK_TX = 0
LINK_RX = 1
DRIVER_UART = 1
DRIVER_TX = 4
DRIVER_RX = 5
LEFT_A = 10
LEFT_B = 11
RIGHT_A = 12
RIGHT_B = 13
KILL = 14
SAFE_BOOT = 15

# (previous AB << 2 | current AB) -> step; 00 -> 01 -> 11 -> 10 -> 00 counts up
_QUAD = (0, 1, -1, 0, -1, 0, 0, 1, 1, 0, 0, -1, 0, -1, 1, 0)


class Quadrature:
    """x4 quadrature counter on two pins, hard-IRQ driven (no allocation in the handler)."""

    def __init__(self, pin_a, pin_b):
        self.a = Pin(pin_a, Pin.IN, Pin.PULL_UP)
        self.b = Pin(pin_b, Pin.IN, Pin.PULL_UP)
        self.ab = (self.a.value() << 1) | self.b.value()
        self.count = 0
        trigger = Pin.IRQ_RISING | Pin.IRQ_FALLING
        self.a.irq(self._edge, trigger, hard=True)
        self.b.irq(self._edge, trigger, hard=True)

    def _edge(self, _pin):
        ab = (self.a.value() << 1) | self.b.value()
        self.count += _QUAD[(self.ab << 2) | ab]
        self.ab = ab


class Encoders:
    """Both wheels' counts on pin interrupts; ``read()`` takes them with interrupts off."""

    def __init__(self):
        self.left = Quadrature(LEFT_A, LEFT_B)
        self.right = Quadrature(RIGHT_A, RIGHT_B)

    def read(self):
        state = machine.disable_irq()
        counts = (self.left.count, self.right.count)
        machine.enable_irq(state)
        return counts


# The PIO program: a 16-entry jump table indexed by (previous << 2 | current), each 2-bit
# sample being B << 1 | A as ``in_(pins, 2)`` shifts them in (pin A at in_base, B next to it).
# It counts as ``_QUAD`` does (whose samples are A << 1 | B). The table must sit at address 0
# (``mov(pc, isr)`` jumps to the sample itself), so the program fills all 32 instructions: a
# PIO block holds it alone, and both encoders' state machines share the one copy.
@rp2.asm_pio(in_shiftdir=rp2.PIO.SHIFT_LEFT, out_shiftdir=rp2.PIO.SHIFT_RIGHT)
def _pio_quadrature():
    jmp("update")  # 00 -> 00
    jmp("decrement")  # 00 -> 01
    jmp("increment")  # 00 -> 10
    jmp("update")  # 00 -> 11: both lines changed, not a valid step
    jmp("increment")  # 01 -> 00
    jmp("update")  # 01 -> 01
    jmp("update")  # 01 -> 10: invalid
    jmp("decrement")  # 01 -> 11
    jmp("decrement")  # 10 -> 00
    jmp("update")  # 10 -> 01: invalid
    jmp("update")  # 10 -> 10
    jmp("increment")  # 10 -> 11
    jmp("update")  # 11 -> 00: invalid
    jmp("increment")  # 11 -> 01
    jmp("decrement")  # 11 -> 10
    jmp("update")  # 11 -> 11
    label("decrement")
    jmp(x_dec, "update")  # X - 1 (falls through to update when X was 0: it wraps)
    label("update")
    mov(isr, x)  # the count, always waiting in the RX FIFO
    push(noblock)
    out(isr, 2)  # the previous sample, kept in the OSR's low 2 bits
    in_(pins, 2)  # shift in the current one: ISR = previous << 2 | current
    mov(osr, isr)  # keep both (the next out() takes the current one as previous)
    mov(pc, isr)  # into the table
    label("increment")
    mov(x, invert(x))  # X + 1 as ~(~X - 1)
    jmp(x_dec, "increment_done")
    label("increment_done")
    mov(x, invert(x))
    jmp("update")
    nop()  # fill to 32 instructions: the table then sits at address 0
    nop()
    nop()
    nop()
    nop()


class PioQuadrature:
    """x4 quadrature counter in a PIO state machine (``sm_id`` 0..3 use PIO block 0)."""

    def __init__(self, sm_id, pin_a, pin_b):
        if pin_b != pin_a + 1:
            raise ValueError("PIO quadrature: B must be the pin after A")
        a = Pin(pin_a, Pin.IN, Pin.PULL_UP)
        b = Pin(pin_b, Pin.IN, Pin.PULL_UP)
        self.sm = rp2.StateMachine(sm_id, _pio_quadrature, freq=machine.freq(), in_base=a)
        self.sm.put((b.value() << 1) | a.value())  # start from the lines' state: no false step
        self.sm.exec("pull()")
        self.sm.exec("set(x, 0)")
        self.sm.active(1)

    def read(self):
        """The count now: drain the FIFO's older values, then take the next push (< 1 us)."""
        for _ in range(self.sm.rx_fifo()):
            self.sm.get()
        v = self.sm.get()
        return v - 0x100000000 if v & 0x80000000 else v


class PioEncoders:
    """Both wheels' counts from the PIO (``read()`` within about 1 us of each other)."""

    def __init__(self):
        self.left = PioQuadrature(0, LEFT_A, LEFT_B)
        self.right = PioQuadrature(1, RIGHT_A, RIGHT_B)

    def read(self):
        return (self.left.read(), self.right.read())


class KillInput:
    """The hardware kill input on GP14 (pulled up; a normally-closed switch to GND)."""

    def __init__(self, pin=KILL):
        self.pin = Pin(pin, Pin.IN, Pin.PULL_UP)

    def active(self):
        return self.pin.value() == 1


class UartLink:
    """The radio link on UART0; non-blocking reads, writes report success."""

    def __init__(self, baud):
        self.uart = UART(LINK_UART, baudrate=baud, tx=Pin(LINK_TX), rx=Pin(LINK_RX), rxbuf=1024)

    def read(self):
        n = self.uart.any()
        return self.uart.read(n) if n else None

    def write(self, data):
        n = self.uart.write(data)
        return n == len(data)


class DriverPort:
    """UART1 TX to the Sabertooth's S1 (8N1)."""

    def __init__(self, baud):
        self.uart = UART(DRIVER_UART, baudrate=baud, tx=Pin(DRIVER_TX), rx=Pin(DRIVER_RX))

    def write(self, data):
        self.uart.write(data)
        return True


def safe_boot():
    """True if the safe-boot pin is held low (leave the board at the REPL for mpremote)."""
    return Pin(SAFE_BOOT, Pin.IN, Pin.PULL_UP).value() == 0


class Board:
    """The HAL bundle core.Loop expects. The hardware watchdog starts last (it cannot stop).

    ``encoders``: "pio" (default) or "irq"; ``kill``: read the kill input on GP14.
    """

    def __init__(self, link_baud=115200, driver_baud=9600, wdt_ms=500, encoders="pio", kill=True):
        self.driver_port = DriverPort(driver_baud)
        self.link = UartLink(link_baud)
        self.encoders = PioEncoders() if encoders == "pio" else Encoders()
        self.kill = KillInput() if kill else None
        self.wdt = WDT(timeout=wdt_ms)
