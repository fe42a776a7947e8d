"""RP2040 (Raspberry Pi Pico) HAL, MicroPython ``machine`` API. Pin numbers are GPn numbers.

======================  ======  =============================================================
signal                  pin     notes
======================  ======  =============================================================
link UART0 TX           GP0     to the XBee's DIN (3.3 V logic)
link UART0 RX           GP1     from the XBee's DOUT
driver UART1 TX         GP4     to the Sabertooth's S1 (one-way; the driver never answers)
left encoder A, B       GP10,11 quadrature, 3.3 V (level-shift 5 V encoders), pulled up
right encoder A, B      GP12,13
safe-boot               GP15    held to GND at reset: main.py does not start the loop
======================  ======  =============================================================

Quadrature is decoded on every edge of A and B in hard interrupts (x4 counting) from a 16-entry
transition table; an invalid transition (both lines changed) counts 0.
"""

import machine
import micropython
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
    def __init__(self):
        self.left = Quadrature(LEFT_A, LEFT_B)
        self.right = Quadrature(RIGHT_A, RIGHT_B)

    def read(self):
        state = machine.disable_irq()
        counts = (self.left.count, self.right.count)
        machine.enable_irq(state)
        return counts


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
    """The HAL bundle core.Loop expects. The hardware watchdog starts last (it cannot stop)."""

    def __init__(self, link_baud=115200, driver_baud=9600, wdt_ms=500):
        self.driver_port = DriverPort(driver_baud)
        self.link = UartLink(link_baud)
        self.encoders = Encoders()
        self.wdt = WDT(timeout=wdt_ms)
