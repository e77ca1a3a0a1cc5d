"""The two cores run whole (their hot loops, not one instruction at a time) over machine set-ups
the lockstep streams leave out, and must end alike: code in external memory with 0 to 5 wait
states or in ideal memory, data in external memory with other wait states, a random bus control
word (SWW, WTCNT), the cache on, the DMA running (with or without TC, incrementing or not,
synchronised or not, timer 1's registers among its ends), timer 0, INTn pulses, LOPOWER from the
start, runs in one piece or in chunks of a few cycles, and
random instruction streams (every form, LOPOWER and IDLE among them) with their interrupt
routine.  The Python core is the reference; compared are the halt, registers, PC, cycles,
instructions, the timing model's totals, violations and the memory the stream touched.

This is how the zero-wait external write's stall, the DMA's run while the CPU idles, the timed
loop's first fetch and the event at the end of an interrupt entry were found (each has a test of
its own worked by hand: test_timing_cpu.py, test_dma.py, test_cpu.py).
"""
import os
import random

import pytest

from emulator import ccore, isa
from emulator.bus import RAM0_START, RAM1_START, Bus
from emulator.core import make_cpu
from emulator.onchip import (BUS_CONTROL, DMA_CONTROL, DMA_COUNT, DMA_DEST, DMA_SOURCE,
                             T_CLKSRC, T_GO, T_HLD, TIMER_BASES)
from emulator.run import bare_reset
from emulator.sched import Scheduler
from emulator.timing import TimingModel, TimingSettings
from tests.emulator.test_ccore_lockstep import CODE, STEPS, address, pick_word

pytestmark = pytest.mark.skipif(ccore.extension() is None,
                                reason=f"compiled core: {ccore.unavailable_reason()}")

#: streams per run (WHOLE_RUN_STREAMS to change it; a few thousand find nothing more today)
STREAMS = int(os.environ.get("WHOLE_RUN_STREAMS", "150"))
CYCLES = 3000
ISR = 0x1800
#: the words of LOPOWER and MAXSPEED (their forms have no operand fields)
LOPOWER, MAXSPEED = (next(f.bits for f in isa.FORMS if f.name == n) for n in ("lopower", "maxspeed"))
DATA = 0x2000                       # external data memory, its own wait states, to 0x3FFF


def _setup(rng):
    """One machine set-up and stream, drawn from rng (the same for both cores)."""
    s = dict(timing=rng.random() < 0.8, code_external=rng.random() < 0.7,
             code_wait=rng.choice((0, 0, 1, 2, 3, 5)), data_wait=rng.choice((0, 1, 2, 4)),
             bus_control=rng.choice((None, rng.getrandbits(13))), timer=rng.random() < 0.6,
             period=rng.randrange(3, 40), chunk=rng.choice((None, None, 7, 50)),
             pins=sorted((rng.randrange(1, CYCLES), rng.randrange(4), rng.randrange(2))
                         for _ in range(rng.choice((0, 0, 3, 10)))))
    cache, dma = rng.random() < 0.3, rng.random() < 0.35
    s["code"] = [pick_word(rng) for _ in range(STEPS)] + [0x60000000 | CODE]     # ... BR CODE
    if rng.random() < 0.2:
        s["code"][0] = LOPOWER                  # the slow clock from the start,
        if rng.random() < 0.5:
            s["code"][rng.randrange(5, STEPS)] = MAXSPEED       # and back later
    s["isr"] = [pick_word(rng) for _ in range(6)] + [0x78000000]                # ... RETI
    s["data"] = [(address(rng), rng.getrandbits(32)) for _ in range(8)]
    regs = {}
    for k in range(8):
        regs[f"r{k}"] = rng.getrandbits(40)
        regs[f"ar{k}"] = address(rng) if rng.random() < 0.9 else rng.getrandbits(32)
    st = rng.getrandbits(14) & 0x3DFF & ~0x1000
    regs.update(dp=rng.randrange(0x100), ir0=rng.choice((1, 2, rng.getrandbits(32))),
                ir1=rng.choice((1, 4, rng.getrandbits(32))),
                bk=rng.choice((0, 5, 16, rng.getrandbits(8))),
                sp=RAM1_START + 0x200 + rng.randrange(0x100),
                ie=rng.getrandbits(11) if rng.random() < 0.5 else 0x100,
                st=st | 0x800 if cache else st)                                # (CE)
    s["regs"] = regs
    places = (RAM0_START, DATA, RAM1_START, 0x4000, TIMER_BASES[1])    # ... timer 1's registers
    s["dma"] = (rng.choice(places) + rng.randrange(0x10), rng.choice(places) + rng.randrange(0x10),
                rng.randrange(1, 20), 0x3 | rng.choice((0, 0x10, 0x40, 0x50, 0xA0)) |
                rng.choice((0, 0x100, 0x200, 0x300))) if dma else None
    return s


def _machine(core, s):
    bus = Bus(unmapped="ignore")
    cpu = make_cpu(bus, Scheduler(16_666_666), core=core)
    bus.map(0, DATA - 1, None, "code", wait_states=s["code_wait"], external=s["code_external"])
    bus.map(DATA, 0x3FFF, None, "data", wait_states=s["data_wait"], external=True)
    bus.map(0x4000, 0x7FFFFF, None, "flat", lazy=True, external=False)
    bus.map(0x80A000, 0xFFFFFF, None, "flat, above", lazy=True, external=False)
    if s["timing"]:
        cpu.timing = TimingModel(TimingSettings())
    bare_reset(cpu)
    for k, w in enumerate(s["code"]):
        bus.poke(CODE + k, w)
    for k, w in enumerate(s["isr"]):
        bus.poke(ISR + k, w)
    for v in range(1, 0x40):
        bus.poke(v, ISR)
    for a, v in s["data"]:
        if not 0x808000 <= a <= 0x8097FF:
            bus.poke(a, v)
    if s["bus_control"] is not None:
        bus.write(BUS_CONTROL, s["bus_control"])
    for k, v in s["regs"].items():
        cpu.set_reg(k, v)
    if s["timer"]:
        bus.write(TIMER_BASES[0] + 8, s["period"])
        bus.write(TIMER_BASES[0], T_GO | T_HLD | T_CLKSRC)
    if s["dma"] is not None:
        src, dst, count, control = s["dma"]
        for reg, v in ((DMA_SOURCE, src), (DMA_DEST, dst), (DMA_COUNT, count),
                       (DMA_CONTROL, control)):
            bus.write(reg, v)
    for t, pin, level in s["pins"]:
        cpu.sched.at(t, cpu.set_pin, pin, level)
    cpu.pc = CODE
    return bus, cpu


def _end(core, s):
    bus, cpu = _machine(core, s)
    if s["chunk"] is None:
        reason = cpu.run(CYCLES)
    else:
        for _ in range(CYCLES // s["chunk"] + 1):
            reason = cpu.run(s["chunk"])
            if reason is not None:
                break
    return (reason, cpu.last_halt[:2] if reason else None, list(cpu.r), cpu.pc, cpu.cycles,
            cpu.instructions, dict(cpu.timing.totals) if s["timing"] else None,
            list(cpu.violations), [bus.peek(a) for a, _ in s["data"]])


def test_whole_runs_agree_across_machine_setups():
    rng = random.Random(0xC31)
    seen = {"dma": 0, "zero-wait code": 0, "cache": 0, "chunks": 0, "pins": 0, "halted": 0,
            "lopower": 0}
    for n in range(STREAMS):
        s = _setup(rng)
        py, c = _end("python", s), _end("c", s)
        assert py == c, f"stream {n}: {dict((k, v) for k, v in s.items() if k not in ('code', 'isr', 'data', 'regs'))}"
        seen["dma"] += s["dma"] is not None
        seen["zero-wait code"] += s["code_external"] and s["code_wait"] == 0
        seen["cache"] += bool(s["regs"]["st"] & 0x800)
        seen["chunks"] += s["chunk"] is not None
        seen["pins"] += bool(s["pins"])
        seen["halted"] += py[0] is not None
        seen["lopower"] += s["code"][0] == LOPOWER
    # every kind of set-up came up (the draws above make each likely in 150 streams; a smaller
    # WHOLE_RUN_STREAMS is a quick look that does not check it)
    if STREAMS >= 150:
        assert all(v > STREAMS // 20 for v in seen.values()), seen
