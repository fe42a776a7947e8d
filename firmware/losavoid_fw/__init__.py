"""losavoid wheel-speed firmware (MicroPython; the core also runs under CPython).

Board-independent modules: ``config`` (every number), ``codec`` (frames), ``control`` (limits,
PID, mixing), ``sabertooth`` (motor-driver bytes), ``core`` (state machine and watchdog).
Board files: ``hal_rp2040`` (Raspberry Pi Pico), ``hal_host`` (pseudo-terminal and simulated
motors, CPython only).
"""
