"""The compiled core in lockstep with the Python core: random instruction streams covering every
form of the instruction table, stepped one instruction at a time on both, comparing after every
step all registers, the PC, cycles and instructions, the timing model's causes, every memory
access (address, value, read/write), violations and halts.

Streams: each instruction is drawn from a uniformly chosen form of emulator.isa.FORMS with random
values in the bits the form leaves free (words that do not decode are drawn again); registers,
memory, ST (flags, OVM, RM, the cache bits, GIE), IE and IF start random, the vectors point into
the code, and timer 0 runs on some streams, so delayed branches, repeats, interrupts (entry and
RETI), traps, IDLE and the illegal/SWI halts all occur.  The run alternates between no timing
model, the model on ideal memory, and the model with the code on the external bus with wait
states and without (where an external write's bus cycles come after the next two fetches).  The Python core is the reference; its fast loops are compared too (a whole stream run
without stepping gives the same final state).
"""
import os
import random

import pytest

from emulator import ccore, isa
from emulator.bus import RAM0_START, RAM1_START
from emulator.decode import decode
from emulator.onchip import T_CLKSRC, T_GO, T_HLD, TIMER_BASES
from emulator.run import bare_reset, build_bare
from emulator.timing import TimingModel, TimingSettings

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

M32 = 0xFFFFFFFF
CODE = 0x001000
ISR = 0x001800
DATA = 0x002000
#: number of random streams (the issue's 10,000 by default; LOCKSTEP_STREAMS to change it)
STREAMS = int(os.environ.get("LOCKSTEP_STREAMS", "10000"))
STEPS = 24


def _reg_value(rng, regs):
    return rng.randrange(8) if regs == "R" else rng.randrange(isa.NUM_REGS)


def _ind16(rng):
    mod = rng.randrange(0x1A)
    disp = rng.getrandbits(8) if mod < 8 else 0
    return mod << 11 | rng.randrange(8) << 8 | disp


def _field_bits(rng, f, address):
    """Random legal bits for one operand field (the decoder's rules, emulator/decode.py)."""
    k = f.kind
    if k == "reg":
        return _reg_value(rng, f.regs) << f.shift
    if k == "g":
        g = rng.choice(f.modes)
        if g == 0:
            src = _reg_value(rng, f.regs)
        elif g == 2:
            src = _ind16(rng)
        else:
            src = rng.getrandbits(16)
        return g << 21 | src
    if k == "t3":
        if rng.random() < 0.5:
            return 1 << f.tbit | (rng.randrange(0x1A) << 3 | rng.randrange(8)) << f.shift
        return _reg_value(rng, f.regs) << f.shift
    if k == "ind8":
        return (rng.randrange(0x1A) << 3 | rng.randrange(8)) << f.shift
    if k in ("r3", "ar3"):
        return rng.randrange(8) << f.shift
    if k == "r1":
        return rng.randrange(2) << f.shift
    if k == "rel16":
        disp = rng.randrange(-8, STEPS) if rng.random() < 0.8 else rng.getrandbits(16)
        return disp & 0xFFFF
    if k == "abs24":
        return (CODE + rng.randrange(STEPS)) if rng.random() < 0.8 else rng.getrandbits(24)
    if k == "regt":
        return rng.randrange(isa.NUM_REGS)
    if k == "trap":
        return rng.getrandbits(5)
    raise AssertionError(k)


def random_word(rng, form):
    conds = list(isa.CONDITIONS)
    for _ in range(50):
        w = form.bits
        for f in form.fields:
            w |= _field_bits(rng, f, CODE)
        if form.cond_shift >= 0:
            w |= rng.choice(conds) << form.cond_shift
        w &= M32
        if decode(w, CODE).form is form:
            return w
    return None


_FORMS = list(isa.FORMS)
_FORM_OF = {}


def stream_machine(code: list[int], n: int, timing: int, core: str):
    """A bare machine of `core` (timing 0: none, 1: the model, 2: the model and code in external
    memory with 3 wait states, 3: with none) with `code` at CODE, AR0-AR7 into RAM block 0 and R0-R7 drawn from
    seed n, SP in RAM block 1: where a random stream starts."""
    kw = dict(external=True, wait_states=3) if timing == 2 else \
        dict(external=True, wait_states=0) if timing == 3 else {}
    bus, sched, cpu = build_bare(timing=timing > 0, core=core, **kw)
    bare_reset(cpu)
    for k, w in enumerate(code):
        bus.poke(CODE + k, w)
    r2 = random.Random(n)
    for k in range(8):
        cpu.set_reg(f"ar{k}", RAM0_START + r2.randrange(0x800))
        cpu.set_reg(f"r{k}", r2.getrandbits(40))
    cpu.set_reg("sp", RAM1_START + 0x300)
    cpu.pc = CODE
    return bus, sched, cpu


def pick_word(rng):
    while True:
        w = random_word(rng, rng.choice(_FORMS))
        if w is not None:
            return w


def stream_both_ways(rng, n: int, timing: int, switch, cycles: int, ends) -> list:
    """Stream n (40 words from rng, looped by BR CODE) run on the Python core with a switch on
    and off (`switch(cpu, on)`), `cycles` long: [ends(bus, cpu, reason) on, off] to compare."""
    code = [pick_word(rng) for _ in range(40)] + [0x60000000 | CODE]     # ... BR CODE
    out = []
    for on in (True, False):
        bus, sched, cpu = stream_machine(code, n, timing, "python")
        switch(cpu, on)
        out.append(ends(bus, cpu, cpu.run(cycles)))
    return out


def address(rng):
    r = rng.random()
    if r < 0.35:
        return RAM0_START + rng.randrange(0x400)
    if r < 0.7:
        return RAM1_START + rng.randrange(0x400)
    if r < 0.95:
        return DATA + rng.randrange(0x800)
    return rng.randrange(0x1000000)          # anywhere, the peripheral bus included


class Pair:
    """The same bare machine on both cores."""

    def __init__(self, timing: int):
        self.machines = []
        for core in ("python", "c"):
            kw = {}
            if timing == 2:
                kw = dict(external=True, wait_states=2)
            elif timing == 3:
                kw = dict(external=True, wait_states=0)
            bus, sched, cpu = build_bare(timing=timing > 0, core=core, **kw)
            if timing:
                cpu.timing = TimingModel(TimingSettings())
            bare_reset(cpu)
            self.machines.append((bus, cpu))
        self.events = [[], []]
        py = self.machines[0][1]
        py.observe(self._py_event)
        self.machines[1][1].m.set_flag("log_accesses", 1)

    interrupts = 0

    def _py_event(self, ev, *info):
        if ev in ("read", "write"):
            self.events[0].append((0 if ev == "read" else 1, info[0], info[1]))
        elif ev == "interrupt":
            Pair.interrupts += 1

    def each(self, fn):
        for bus, cpu in self.machines:
            fn(bus, cpu)


def state(cpu):
    return (list(cpu.r), cpu.pc, cpu.cycles, cpu.instructions, bool(cpu.idle))


def test_lockstep_random_streams():
    rng = random.Random(0x31C)
    pairs = [Pair(0), Pair(1), Pair(2), Pair(3)]
    seen_forms = set()
    steps = 0
    halts = {}
    for n in range(STREAMS):
        pair = pairs[n % len(pairs)]
        code = [pick_word(rng) for _ in range(STEPS)]
        isr = [pick_word(rng) for _ in range(6)] + [0x78000000]        # ... RETI
        data = [(address(rng), rng.getrandbits(32)) for _ in range(8)]
        regs = {}
        for k in range(8):
            regs[f"r{k}"] = rng.getrandbits(40)
            regs[f"ar{k}"] = address(rng) if rng.random() < 0.9 else rng.getrandbits(32)
        regs.update(dp=rng.randrange(0x100) if rng.random() < 0.5 else 0x80,
                    ir0=rng.choice((1, 2, 3, rng.getrandbits(32))),
                    ir1=rng.choice((1, 4, rng.getrandbits(32))),
                    bk=rng.choice((0, 1, 5, 16, rng.getrandbits(8))),
                    sp=RAM1_START + 0x200 + rng.randrange(0x100),
                    rs=CODE + rng.randrange(STEPS), re=CODE + rng.randrange(STEPS),
                    rc=rng.choice((0, 1, 3, rng.getrandbits(32))),
                    ie=rng.getrandbits(11) if rng.random() < 0.5 else 0,
                    iof=rng.getrandbits(8))
        st = rng.getrandbits(14) & 0x3DFF & ~0x1000
        if_ = rng.getrandbits(11) if rng.random() < 0.3 else 0
        timer = rng.random() < 0.2
        period = rng.randrange(5, 40)

        first = n < 3

        def setup(bus, cpu):
            for k, w in enumerate(code):
                bus.poke(CODE + k, w)
            for k, w in enumerate(isr):
                bus.poke(ISR + k, w)
            if first:
                for v in range(1, 0x40):
                    bus.poke(v, ISR + (v % 4))
            for a, v in data:
                if not 0x808000 <= a <= 0x8097FF:
                    bus.poke(a, v)
            for k, v in regs.items():
                cpu.set_reg(k, v)
            cpu.set_reg("st", st)
            cpu.set_reg("if", if_)
            if timer:
                bus.write(TIMER_BASES[0] + 8, period)
                bus.write(TIMER_BASES[0], T_GO | T_HLD | T_CLKSRC)
            cpu.pc = CODE

        pair.each(setup)
        pair.events = [[], []]
        pair.machines[1][1].m.take_accesses()
        (pbus, pcpu), (cbus, ccpu) = pair.machines
        for step in range(STEPS + 8):
            pc = pcpu.pc
            word = pbus.peek(pc)
            pr = pcpu.step()
            cr = ccpu.step()
            if pr != cr or state(pcpu) != state(ccpu) or \
                    pair.events[0] != ccpu.m.take_accesses() or \
                    (pcpu.timing is not None and pr is None and not pcpu.idle and
                     pcpu.last_causes != ccpu.last_causes) or pcpu.violations != ccpu.violations:
                where = f"stream {n} step {step} pc 0x{pc:06x} {decode(word, pc).mnemonic} " \
                        f"({word:08x})"
                assert pr == cr, where
                assert state(pcpu) == state(ccpu), where
                assert pcpu.last_causes == ccpu.last_causes, where
                assert pcpu.violations == ccpu.violations, where
                raise AssertionError(f"{where}: accesses differ")
            pair.events[0].clear()
            f = _FORM_OF.get(word)
            if f is None:
                f = _FORM_OF[word] = decode(word, pc).form
            if f is not None:
                seen_forms.add(id(f))
            steps += 1
            if pr is not None:
                assert pcpu.last_halt == ccpu.last_halt, f"stream {n} step {step}"
                halts[pr] = halts.get(pr, 0) + 1
                break
        # memory the stream touched, on both (the accesses were compared step by step)
        for a in [a for a, _ in data] + [regs["sp"] + k for k in range(-2, 6)]:
            if not 0x808000 <= a <= 0x8097FF:
                assert pair.machines[0][0].peek(a) == pair.machines[1][0].peek(a), (n, hex(a))
    missing = [f.name for f in isa.FORMS if id(f) not in seen_forms]
    assert not missing, f"forms never executed: {missing}"
    assert steps > STREAMS * 10
    if STREAMS >= 1000:
        assert Pair.interrupts > STREAMS // 100, Pair.interrupts
        assert halts.get("idle", 0) and halts.get("swi", 0), halts


@pytest.mark.parametrize("timing", [0, 1, 2, 3])
def test_fast_loops_agree(timing):
    """Whole streams run without stepping (the Python core's fast/timed loops) end in the same
    state on both cores."""
    rng = random.Random(timing + 7)
    for n in range(60):
        code = [pick_word(rng) for _ in range(40)] + [0x60000000 | CODE]     # ... BR CODE
        ends = []
        for core in ("python", "c"):
            bus, sched, cpu = stream_machine(code, n, timing, core)
            reason = cpu.run(600)
            ends.append((reason, state(cpu), cpu.last_halt, cpu.violations,
                         cpu.timing.totals if cpu.timing else None))
        assert ends[0] == ends[1], n
