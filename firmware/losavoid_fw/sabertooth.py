"""Sabertooth 2x12 serial encoders: duty in [-1, 1] per motor -> bytes for the driver's S1 input.

Motor 1 (M1) is the left wheel, motor 2 (M2) the right wheel. A duty that is not a finite number
is sent as 0 (stop), never as a full-speed byte.

* Simplified serial (one byte per motor, no checksum, no timeout): M1 1 (full reverse) .. 64
  (stop) .. 127 (full forward), M2 128 (full reverse) .. 192 (stop) .. 255 (full forward), 0 =
  both stop. M2 has 64 steps in reverse and 63 forward, as the driver's manual lays them out.
* Packetized serial (address, command, data 0..127, checksum = (address + command + data) & 127):
  commands 0/1 M1 forward/backward, 4/5 M2 forward/backward, 14 serial timeout in 100 ms units
  (0 = off). The timeout is the driver's own watchdog: it stops the motors if the firmware stops
  sending (a crash or a hung loop), independent of the firmware's watchdog. The driver learns
  the baud rate from a first byte 0xAA (``AUTOBAUD``), which ``start`` sends before any packet.
"""

SIMPLIFIED_STOP_ALL = 0
M1_FORWARD = 0
M1_BACKWARD = 1
M2_FORWARD = 4
M2_BACKWARD = 5
SERIAL_TIMEOUT = 14
AUTOBAUD = 0xAA


def _clip(d):
    """``d`` in [-1, 1]; 0 for NaN or an infinity (a broken value stops, never drives)."""
    if d - d != 0.0:
        return 0.0
    return min(1.0, max(-1.0, d))


class Simplified:
    """Simplified-serial encoder (DIP switches select the mode and the baud rate)."""

    def start(self):
        """Bytes to send once at boot: stop both motors."""
        return bytes((SIMPLIFIED_STOP_ALL,))

    def drive(self, left, right):
        """Bytes for duties ``left`` (M1) and ``right`` (M2) in [-1, 1]."""
        m1 = 64 + int(round(_clip(left) * 63))
        d2 = _clip(right)
        m2 = 192 + int(round(d2 * (64 if d2 < 0.0 else 63)))
        return bytes((m1, m2))

    def stop(self):
        """Bytes that stop both motors now."""
        return bytes((SIMPLIFIED_STOP_ALL,))


def packet(address, command, data):
    """One packetized-serial packet."""
    return bytes((address, command, data, (address + command + data) & 0x7F))


class Packetized:
    """Packetized-serial encoder at ``address`` (128..135) with the driver's serial timeout."""

    def __init__(self, address=128, timeout_ms=300):
        if not 128 <= address <= 135:
            raise ValueError(f"sabertooth address: {address} is not in 128 .. 135")
        self.address = address
        self.timeout_units = min(127, max(1, (timeout_ms + 99) // 100))

    def start(self):
        """Bytes to send once at boot: autobaud, set the serial timeout, stop both motors.

        The driver needs about 2 s after power-up before it reads the autobaud byte; the
        board's boot takes longer than that when both are powered together.
        """
        timeout = packet(self.address, SERIAL_TIMEOUT, self.timeout_units)
        return bytes((AUTOBAUD,)) + timeout + self.stop()

    def _motor(self, fwd, back, d):
        d = _clip(d)
        speed = int(round(abs(d) * 127))
        return packet(self.address, fwd if d >= 0 else back, speed)

    def drive(self, left, right):
        """Bytes for duties ``left`` (M1) and ``right`` (M2) in [-1, 1]."""
        return self._motor(M1_FORWARD, M1_BACKWARD, left) + self._motor(
            M2_FORWARD, M2_BACKWARD, right
        )

    def stop(self):
        """Bytes that stop both motors now."""
        return self.drive(0.0, 0.0)


def make(driver, timeout_ms):
    """The encoder for a DRIVER config dict (config.py); ``timeout_ms`` for packetized serial."""
    if driver["mode"] == "simplified":
        return Simplified()
    if driver["mode"] == "packetized":
        return Packetized(driver["address"], timeout_ms)
    mode = driver["mode"]
    raise ValueError(f"driver mode: {mode!r} (expected simplified or packetized)")
