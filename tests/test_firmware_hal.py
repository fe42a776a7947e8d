"""The RP2040 HAL's PIO quadrature program, assembled and stepped on the host.

No board here: ``rp2``, ``machine`` and ``micropython`` are stand-ins that record the program
(as ``rp2.asm_pio`` does, from the function's body) and a small interpreter of the eight PIO
instructions it uses steps it against quadrature waveforms. This checks the decode table,
the direction (the same as the pin-interrupt decoder's) and the program's layout, not its
timing on silicon, which only a board shows (``hal_check`` and the bring-up's direction test).
"""

import importlib
import random
import sys
import types

import pytest

MASK = 0xFFFFFFFF


class _Asm:
    """Records instructions; labels resolve after the body ran."""

    def __init__(self):
        self.prog, self.labels = [], {}

    def names(self):
        def op(name):
            return lambda *args: self.prog.append((name, *args))

        out = {n: op(n) for n in ("jmp", "mov", "push", "out", "in_", "nop")}
        out["label"] = lambda name: self.labels.__setitem__(name, len(self.prog))
        out["invert"] = lambda reg: ("invert", reg)
        for reg in ("x", "y", "isr", "osr", "pc", "pins", "x_dec", "noblock", "null"):
            out[reg] = reg
        return out


def _fake_board_modules(monkeypatch):
    rp2 = types.ModuleType("rp2")
    rp2.PIO = types.SimpleNamespace(SHIFT_LEFT=0, SHIFT_RIGHT=1)

    def asm_pio(**kw):
        def deco(f):
            asm = _Asm()
            exec(f.__code__, asm.names())
            return {"prog": asm.prog, "labels": asm.labels, "kw": kw}

        return deco

    rp2.asm_pio = asm_pio
    machine = types.ModuleType("machine")
    for name in ("UART", "WDT", "Pin"):
        setattr(machine, name, object)
    micropython = types.ModuleType("micropython")
    micropython.alloc_emergency_exception_buf = lambda n: None
    for m in (rp2, machine, micropython):
        monkeypatch.setitem(sys.modules, m.__name__, m)
    monkeypatch.delitem(sys.modules, "losavoid_fw.hal_rp2040", raising=False)
    return importlib.import_module("losavoid_fw.hal_rp2040")


class _Pio:
    """One state machine: X, ISR, OSR, PC and an RX FIFO of 4 (the instructions used)."""

    def __init__(self, program, ab_start):
        self.prog, self.labels = program["prog"], program["labels"]
        self.x, self.isr, self.osr, self.pc, self.fifo = 0, 0, ab_start, 0, []
        self.pins = ab_start  # B << 1 | A, as in_(pins, 2) reads them

    def _src(self, s):
        if isinstance(s, tuple):
            return ~self._src(s[1]) & MASK
        return {"x": self.x, "isr": self.isr, "osr": self.osr, "null": 0}[s]

    def step(self):
        ins = self.prog[self.pc]
        self.pc += 1
        name = ins[0]
        if name == "jmp":
            if len(ins) == 2:
                self.pc = self.labels[ins[1]]
            else:  # x_dec: jump if X was non-zero; X decrements either way
                nonzero = self.x != 0
                self.x = (self.x - 1) & MASK
                if nonzero:
                    self.pc = self.labels[ins[2]]
        elif name == "mov":
            value = self._src(ins[2])
            if ins[1] == "pc":
                self.pc = value
            else:
                setattr(self, ins[1], value)
        elif name == "push":
            if len(self.fifo) < 4:
                self.fifo.append(self.isr)
            self.isr = 0
        elif name == "out":  # out(isr, 2): the OSR's low bits into the ISR, OSR shifts right
            self.isr = self.osr & 3
            self.osr >>= 2
        elif name == "in_":  # in_(pins, 2): shift left
            self.isr = ((self.isr << 2) | self.pins) & MASK
        self.pc %= 32

    def read(self):
        """What ``PioQuadrature.read`` gets: drain the FIFO, then the next value pushed."""
        self.fifo.clear()
        for _ in range(32):
            if self.fifo:
                v = self.fifo[0]
                return v - (1 << 32) if v & 0x80000000 else v
            self.step()
        raise AssertionError("the program pushed nothing in 32 instructions")


def _waveform(seed, n=400):
    """Quadrature states (A, B) of a wheel going back and forth, one valid step at a time."""
    order = [(0, 0), (0, 1), (1, 1), (1, 0)]  # A << 1 | B: 0, 1, 3, 2 counts up in _QUAD
    r = random.Random(seed)
    i, out = 0, [(0, 0)]
    direction = 1
    for _ in range(n):
        if r.random() < 0.05:
            direction = -direction
        i = (i + direction) % 4
        out.append(order[i])
    return out


@pytest.mark.parametrize("seed", range(4))
def test_pio_program_counts_like_the_interrupt_decoder(monkeypatch, seed):
    hal = _fake_board_modules(monkeypatch)
    program = hal._pio_quadrature
    assert len(program["prog"]) == 32  # fills the PIO memory: the table sits at address 0
    assert program["labels"]["update"] > 15  # the table is the first 16 instructions
    wave = _waveform(seed)
    a0, b0 = wave[0]
    sm = _Pio(program, (b0 << 1) | a0)
    irq_count, prev = 0, (a0 << 1) | b0
    for a, b in wave[1:]:
        sm.pins = (b << 1) | a
        for _ in range(12):  # at least one whole pass of the loop per line change
            sm.step()
        cur = (a << 1) | b
        irq_count += hal._QUAD[(prev << 2) | cur]
        prev = cur
        assert sm.read() == irq_count
    assert irq_count != 0


def test_pio_program_counts_below_zero_and_back(monkeypatch):
    hal = _fake_board_modules(monkeypatch)
    sm = _Pio(hal._pio_quadrature, 0)
    backwards = [(0, 0), (1, 0), (1, 1), (0, 1), (0, 0)] * 3  # down 12 counts
    for a, b in backwards:
        sm.pins = (b << 1) | a
        for _ in range(12):
            sm.step()
    assert sm.read() == -12
