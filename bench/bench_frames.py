"""Robot frames: fuzz the receivers with random and mutated frames; encode/decode cost per frame.

Fuzz (exits 1 on any crash or any accepted bad frame):

* signed link (a receiver at the robot's end, key set, session fixed): >= 1,000,000 inputs:
  random garbage, bit flips, byte substitutions, truncations, insertions, deletions, two frames
  spliced, an immediate replay, a frame signed with the wrong key, and genuine frames that must
  still be refused: reflected (the robot's own TELEM sent back), reordered (an older genuine
  frame after a newer one), wrapped (a genuine frame from 25,536 .. 40,000 or 65,536 frames
  back, what a 16-bit window took as ahead), another robot's, and one from before a reboot
  (another session, seq ahead). "Bad" = any accepted frame that is not authentic and current
  (the trial's genuine frame, or the other genuine frame a splice may rebuild whole), or more
  than one frame accepted from one input.
* differential: the firmware codec (run under CPython) gets a share of the same inputs and must
  accept and reject exactly what the host receiver does, with the same counters.
* unsigned link (CRC only): single-bit flips of the raw frame (which CRC-16 always detects)
  must all be rejected; for multi-byte corruption the accepted count is printed beside the
  2^-16 a 16-bit CRC lets through, as the reason to sign frames.

Costs: us per frame to encode and to decode a CMD_VEL, signed and unsigned, host and firmware
codec (best of 5 interleaved rounds; the machine is shared, so compare within one run).
"""

import random
import sys
import time

from cobs import cobs

from losavoid.robot import protocol as proto
from losavoid_fw import codec

KEY = bytes(range(100, 132))
WRONG = bytes(range(1, 33))
N_SIGNED = 1_000_000  # or the first command-line argument
N_DIFF_EVERY = 8  # every 8th input also goes through the firmware codec
N_UNSIGNED = 200_000


def random_message(r: random.Random, to_robot: bool = True) -> proto.Message:
    """A message of one direction (the PC's to the robot, or the robot's to the PC)."""
    k = r.random()
    if not to_robot:
        if k < 0.8:
            return proto.Telem(
                r.randint(-(10**6), 10**6), r.randint(-(10**6), 10**6), 400, 410, 400, 0, 1, 0, 7
            )
        return proto.Imu(r.randint(0, 10**6), 0.1, 0.2, -0.3)
    if k < 0.8:
        return proto.CmdVel(r.randint(-800, 800), r.randint(-4000, 4000), r.choice((0, 250)))
    if k < 0.9:
        return proto.Heartbeat()
    if k < 0.95:
        return proto.Arm(r.randint(1, 2**32 - 1))
    return proto.Estop()


SESSION = 0x5E5510E5
ROBOT = 3
STALE = ("reflected", "reordered", "wrapped", "other-robot", "before-reboot")


def stale(r: random.Random, kind: str, seq: int) -> bytes:
    """A genuine frame (right key) that the robot's end must still refuse after frame ``seq``."""
    m = random_message(r, to_robot=True)
    ids = {"robot": ROBOT, "session": SESSION}
    if kind == "reflected":
        back = random_message(r, to_robot=False)
        return proto.encode(back, seq + r.randint(1, 10**6), 0, KEY, **ids)
    if kind == "reordered":
        return proto.encode(m, seq - r.randint(0, 50), 0, KEY, **ids)
    if kind == "wrapped":
        back = r.choice((r.randint(25_536, 40_000), 65_536, 32_768))
        return proto.encode(m, seq - back, 0, KEY, **ids)
    if kind == "other-robot":
        return proto.encode(m, seq + 1, 0, KEY, robot=ROBOT + 1, session=SESSION)
    return proto.encode(m, seq + r.randint(1, 10**6), 0, KEY, robot=ROBOT, session=SESSION ^ 1)


def mutate(r: random.Random, good: bytes, other: bytes, seq: int) -> tuple[str, bytes]:
    """One fuzz input derived from the genuine wire frame ``good`` (seq ``seq``)."""
    kind = r.randrange(15)
    if kind >= 10:
        name = STALE[kind - 10]
        return name, good + stale(r, name, seq)
    b = bytearray(good)
    body = len(b) - 1  # never the trailing delimiter (that just drops the frame)
    if kind == 0:
        return "random", bytes(r.randrange(1, 256) for _ in range(r.randint(1, 70))) + b"\x00"
    if kind == 1:
        for _ in range(r.randint(1, 8)):
            bit = r.randrange(8 * body)
            b[bit // 8] ^= 1 << (bit % 8)
        if bytes(b) == good:
            b[0] ^= 1
        return "bitflip", bytes(b)
    if kind == 2:
        for _ in range(r.randint(1, 4)):
            i = r.randrange(body)
            b[i] = (b[i] + r.randrange(1, 256)) % 256
        return "substitute", bytes(b)
    if kind == 3:
        return "truncate", bytes(b[: r.randrange(0, body)]) + b"\x00"
    if kind == 4:
        i = r.randrange(body)
        b[i:i] = bytes(r.randrange(1, 256) for _ in range(r.randint(1, 6)))
        return "insert", bytes(b)
    if kind == 5:
        i = r.randrange(body)
        del b[i : i + r.randint(1, 4)]
        if not b.endswith(b"\x00"):
            b += b"\x00"
        return "delete", bytes(b)
    if kind == 6:
        cut = r.randrange(1, body)
        return "splice", bytes(b[:cut]) + other[r.randrange(len(other) - 1) :]
    if kind == 7:
        return "replay", good + good
    if kind == 8:
        m = random_message(r)
        return "forged", proto.encode(
            m, seq + r.randint(1, 30000), 0, WRONG, robot=ROBOT, session=SESSION
        )
    return "zeros", bytes(b[: r.randrange(body)]) + b"\x00" + bytes(b[r.randrange(body) :])


def fuzz_signed() -> tuple[int, int, dict[str, int], int, int]:
    r = random.Random(20261215)
    way = proto.Direction.TO_ROBOT
    host = proto.Receiver(KEY, ROBOT, way, SESSION)
    ref = proto.Receiver(KEY, ROBOT, way, SESSION)  # the differential run's host receiver
    fw = codec.Receiver(KEY, ROBOT, SESSION)
    crashes = bad = disagree = diff_n = 0
    by_kind: dict[str, int] = {}
    tx = proto.Sender(KEY, ROBOT, way, SESSION, seq=100_000)
    other = tx.encode(proto.Heartbeat(), 0)
    other_frame = proto.unpack(cobs.decode(other[:-1]), KEY)
    t0 = time.perf_counter()
    for i in range(N_SIGNED):
        seq = tx.seq
        good = tx.encode(random_message(r), i)
        kind, data = mutate(r, good, other, seq)
        by_kind[kind] = by_kind.get(kind, 0) + 1
        host.reset()
        host.session = SESSION  # the robot's end: its session is fixed
        try:
            frames = host.feed(data)
        except Exception:
            crashes += 1
            continue
        if frames:
            # authentic frames: this trial's and, for a splice, the other genuine frame (a
            # splice can rebuild it whole; the receiver was reset, so accepting it is right)
            genuine = [proto.unpack(cobs.decode(good[:-1]), KEY), other_frame]
            if len(frames) > 1 or frames[0] not in genuine:
                bad += 1
        if i % N_DIFF_EVERY == 0:
            diff_n += 1
            ref.reset()
            ref.session = SESSION
            ref.counts = dict.fromkeys(proto.REASONS, 0)
            fw.reset(SESSION)
            fw.counts = [0] * len(codec.REASONS)
            try:
                got_fw = [f[2] for f in fw.feed(data)]
            except Exception:
                crashes += 1
                got_fw = None
            got_h = [f.seq for f in ref.feed(data)]
            if got_fw != got_h or fw.counts != [ref.counts[k] for k in proto.REASONS]:
                disagree += 1
        if (i + 1) % (N_SIGNED // 5) == 0:
            rate = (i + 1) / (time.perf_counter() - t0)
            print(f"  signed fuzz: {i + 1:>9,} inputs, {rate:,.0f}/s", flush=True)
    return crashes, bad, by_kind, disagree, diff_n


def fuzz_unsigned() -> tuple[int, int, int, int]:
    r = random.Random(7)
    rx = proto.Receiver(None, 0, proto.Direction.TO_ROBOT, SESSION)
    flips_accepted = multi_accepted = multi_n = crashes = 0
    for i in range(N_UNSIGNED):
        raw = proto.pack(random_message(r), i, i, session=SESSION)
        bad = bytearray(raw)
        bit = r.randrange(8 * len(raw))
        bad[bit // 8] ^= 1 << (bit % 8)
        rx.reset()
        rx.session = SESSION
        try:
            if rx.feed(cobs.encode(bytes(bad)) + b"\x00"):
                flips_accepted += 1
        except Exception:
            crashes += 1
        # multi-byte corruption of the raw frame (3 random bytes replaced)
        multi = bytearray(raw)
        for _ in range(3):
            multi[r.randrange(len(raw))] = r.randrange(256)
        if bytes(multi) == raw:
            continue
        multi_n += 1
        rx.reset()
        rx.session = SESSION
        try:
            multi_accepted += len(rx.feed(cobs.encode(bytes(multi)) + b"\x00"))
        except Exception:
            crashes += 1
    return crashes, flips_accepted, multi_accepted, multi_n


def cost_us() -> dict[str, float]:
    """us per frame, best of 5 interleaved rounds of 20,000 frames each."""
    n = 20_000
    msg = proto.CmdVel(412, -1234, 250)
    mac = codec.link_mac(KEY, True, 0)
    fields = msg.fields()
    signed = [proto.encode(msg, s + 1, s, KEY, session=SESSION) for s in range(n)]
    plain = [proto.encode(msg, s + 1, s, session=SESSION) for s in range(n)]

    def host_encode(key):
        return lambda: [proto.encode(msg, s + 1, s, key, session=SESSION) for s in range(n)]

    def fw_encode(m):
        return lambda: [codec.encode(1, fields, s + 1, s, m, 0, SESSION) for s in range(n)]

    def host_decode(frames, key):
        def go():
            rx = proto.Receiver(key, 0, proto.Direction.TO_ROBOT, SESSION)
            for f in frames:
                rx.feed(f)

        return go

    def fw_decode(frames, key):
        def go():
            rx = codec.Receiver(key, 0, SESSION)
            for f in frames:
                rx.feed(f)

        return go

    cases = {
        "host encode, signed": host_encode(KEY),
        "host encode, unsigned": host_encode(None),
        "host decode, signed": host_decode(signed, KEY),
        "host decode, unsigned": host_decode(plain, None),
        "firmware codec encode, signed": fw_encode(mac),
        "firmware codec encode, unsigned": fw_encode(None),
        "firmware codec decode, signed": fw_decode(signed, KEY),
        "firmware codec decode, unsigned": fw_decode(plain, None),
    }
    best = dict.fromkeys(cases, float("inf"))
    for _ in range(5):
        for name, fn in cases.items():
            t0 = time.perf_counter()
            fn()
            best[name] = min(best[name], (time.perf_counter() - t0) / n * 1e6)
    return best


def main() -> int:
    global N_SIGNED
    if len(sys.argv) > 1:
        N_SIGNED = int(sys.argv[1])
    t0 = time.perf_counter()
    crashes, bad, by_kind, disagree, diff_n = fuzz_signed()
    kinds = ", ".join(f"{k} {v:,}" for k, v in sorted(by_kind.items()))
    print(f"signed fuzz: {N_SIGNED:,} inputs ({kinds})")
    print(f"  crashes {crashes}, accepted bad frames {bad}")
    print(f"  firmware codec vs host receiver on {diff_n:,} of them: {disagree} disagreements")
    c2, flips, multi_acc, multi_n = fuzz_unsigned()
    print(f"unsigned (CRC only): {N_UNSIGNED:,} single-bit flips, {flips} accepted, {c2} crashes")
    print(
        f"  3-byte corruption: {multi_acc} of {multi_n:,} accepted "
        f"(a 16-bit CRC lets ~{multi_n / 65536:.1f} through: sign the link)"
    )
    print(f"fuzz time {time.perf_counter() - t0:.1f} s")
    costs = cost_us()
    print("cost per CMD_VEL frame (us, best of 5; CPython, machine shared):")
    for name, us in costs.items():
        print(f"  {name:<34} {us:7.2f}")
    ok = crashes == 0 and c2 == 0 and bad == 0 and disagree == 0 and flips == 0
    print("PASS" if ok else "FAIL")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())
