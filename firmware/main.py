"""Board entry point (copied to the board as main.py). See docs/robot.md "Flashing".

Boots DISARMED, stops the motors, then runs the control loop forever. A key file ``key.hex``
(hex text) on the board's flash makes every frame signed; without it the firmware accepts only
unsigned frames. ``robot.json`` (written by ``losavoid bringup``) overrides config.py's
settings by section and name: wheel signs, geometry, gains, limits; a name it does not know
stops the boot with a KeyError. Hold GP15 to GND at reset to stay at the REPL instead.
"""

import binascii
import time

from losavoid_fw import config, core, hal_rp2040, sabertooth


def load_key():
    try:
        with open("key.hex") as f:
            return binascii.unhexlify("".join(f.read().split()))
    except OSError:
        return None


def main():
    cfg = config.load("robot.json")
    fw = core.Firmware.from_config(cfg, key=load_key())
    driver = config.merged(config.DRIVER, cfg.get("DRIVER", {}))
    kill = config.merged(config.KILL, cfg.get("KILL", {}))
    wd = fw.watchdog
    board = hal_rp2040.Board(
        115200, driver["baud"], wd["board_wdt_ms"], kill=bool(kill["kill_input"])
    )
    loop = core.Loop(fw, board, sabertooth.make(driver, wd["driver_timeout_ms"]))
    now = 0
    last = time.ticks_ms()
    while True:
        t = time.ticks_ms()
        now += time.ticks_diff(t, last)
        last = t
        loop.poll(now)
        time.sleep_ms(1)


if not hal_rp2040.safe_boot():
    main()
