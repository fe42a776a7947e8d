"""Conformance check of a HAL: what ``core.Loop`` needs from a board, tried on the board itself.

Runs under MicroPython and CPython. On a board, with the motors' power OFF (it writes stop
bytes to the driver):

    >>> from losavoid_fw import hal_rp2040, hal_check
    >>> hal_check.report(hal_rp2040.Board())  # the hardware watchdog then resets the board

The host HAL (``hal_host.HostHal``) is the reference implementation and passes it in the tests.
A HAL is an object with these attributes (docs/robot.md, "Porting to another board"):

* ``link``: ``read() -> bytes or None`` without waiting (None or b"" when nothing arrived),
  ``write(bytes) -> bool`` (False when the bytes did not all fit; never blocks for long);
* ``encoders``: ``read() -> (left, right)``, two ints, the x4 quadrature counts since boot
  (any sign convention: the robot config's encoder signs fix it), read consistently (both
  from the same instant, no torn multi-word read);
* ``driver_port``: ``write(bytes)``, the motor driver's serial input;
* ``wdt``: ``feed()``, the board's hardware watchdog (a stand-in where there is none);
* ``kill``: ``active() -> bool``, the hardware kill input, True while it forces duty 0 (a cut
  wire must read True), or None on a board without one;
* optionally ``read_imu()``: None on a board without an IMU.
"""

from . import sabertooth


def _is_bytes(x):
    return isinstance(x, (bytes, bytearray))


def check(hal, reads=20):
    """A list of problems (strings), empty when ``hal`` conforms. Writes only stop bytes."""
    problems = []

    def need(obj, name, method):
        part = getattr(obj, name, None)
        if part is None or not callable(getattr(part, method, None)):
            problems.append(name + "." + method + "() missing")
            return None
        return part

    link = need(hal, "link", "read")
    if link is not None:
        for _ in range(reads):
            data = link.read()
            if data is not None and not _is_bytes(data):
                problems.append("link.read() returned " + type(data).__name__)
                break
        if not callable(getattr(link, "write", None)):
            problems.append("link.write() missing")
        else:
            ok = link.write(b"")
            if ok is not True and ok is not False:
                problems.append("link.write() returned " + repr(ok) + ", not a bool")
    enc = need(hal, "encoders", "read")
    if enc is not None:
        for _ in range(reads):
            counts = enc.read()
            if not (isinstance(counts, tuple) and len(counts) == 2):
                problems.append("encoders.read() returned " + repr(counts) + ", not 2 counts")
                break
            if not (isinstance(counts[0], int) and isinstance(counts[1], int)):
                problems.append("encoders.read() counts are not ints: " + repr(counts))
                break
    port = need(hal, "driver_port", "write")
    if port is not None:
        port.write(sabertooth.Simplified().stop())
    wdt = need(hal, "wdt", "feed")
    if wdt is not None:
        wdt.feed()
    if not hasattr(hal, "kill"):
        problems.append("kill missing (None on a board without a kill input)")
    elif hal.kill is not None:
        if not callable(getattr(hal.kill, "active", None)):
            problems.append("kill.active() missing")
        else:
            level = hal.kill.active()
            if level is not True and level is not False:
                problems.append("kill.active() returned " + repr(level) + ", not a bool")
    imu = getattr(hal, "read_imu", None)
    if imu is not None and not callable(imu):
        problems.append("read_imu is not callable")
    return problems


def report(hal):
    """Print the check's verdict; True when the HAL conforms."""
    problems = check(hal)
    for p in problems:
        print("HAL: " + p)
    print("HAL: conforms" if not problems else "HAL: " + str(len(problems)) + " problem(s)")
    return not problems
