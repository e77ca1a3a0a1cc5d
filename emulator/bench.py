"""`python -m emulator bench`: emulator speed in M instructions per second (median of runs).

Two loops, assembled with the project's assembler and run on the bare machine (fast path):
  int   an integer / address-register loop: load, add, logical op, store with AR post-modify,
        DB loop counter (standard branch)
  float a float multiply-accumulate: MPYF3 || ADDF3 with two indirect operands under RPTS/RPTB
Each loop runs without a timing model (base cycles) and with one (the bare runner's
default ideal flat memory, code there, data in internal RAM blocks 0 and 1), and "timed ext2"
runs the integer loop from external memory with 2 wait states (every instruction timed by the
model).  Each figure is the median of --runs runs (default 5); instructions / host seconds.  The
host clock is used only here, to measure the emulator, never inside emulated behaviour.
"""
from __future__ import annotations

import argparse
import statistics
import sys
import time

from .bus import RAM0_START, RAM1_START

#: bounds of the options (the integer loop stores a word per iteration: 10M iterations is 40 MB
#: of emulated RAM and minutes on the Python core; our choice)
MAX_ITERATIONS = 10_000_000
MAX_RUNS = 1000
#: --iterations' default per core (our choice): the compiled core's runs last tens of
#: milliseconds (at 40,000 the timed float loop ran 1.2 ms, and its figure moved by a tenth with
#: the machine), the Python core's about a second
DEFAULT_ITERATIONS = {"c": 1_000_000, "python": 40_000}

INT_LOOP = """
        .text
start:  ldi 0, r0
        ldi 0, r1
loop:   ldi *ar0++, r2
        addi r2, r0
        xor r0, r1
        sti r1, *ar2++(1)
        addi 1, r3
        subi 1, ar3
        db ar1, loop
        idle
"""

FLOAT_LOOP = """
        .text
start:  nop
        rptb e
        ldi ar4, ar0
        ldi ar5, ar1
        mpyf3 *ar0++, *ar1++, r0 || addf3 r0, r2, r2
        mpyf3 *ar0++, *ar1++, r0 || addf3 r0, r2, r2
        mpyf3 *ar0++, *ar1++, r0 || addf3 r0, r2, r2
e:      mpyf3 *ar0++, *ar1++, r0 || addf3 r0, r2, r2
        idle
"""


def _machine(src: str, timing: bool = False, wait_states: int = 0, core: str | None = None):
    from .asm import assemble
    from .run import bare_reset, build_bare, load_into
    res = assemble(src, "<bench>")
    if res.errors:
        raise RuntimeError("bench program does not assemble: " + "; ".join(res.errors))
    bus, sched, cpu = build_bare(timing=timing, external=wait_states > 0, wait_states=wait_states,
                                 core=core)
    load_into(bus, res.image)
    bare_reset(cpu)
    cpu.pc = res.image.symbols["start"].value
    return cpu


def kernel(kind: str, n: int, timing: bool = False, wait_states: int = 0,
           core: str | None = None):
    """The CPU of loop `kind` ("int" or "float") with `n` iterations, ready to run to its IDLE
    (the tests run the same machines step by step)."""
    if kind == "int":
        cpu = _machine(INT_LOOP, timing, wait_states, core)
        cpu.set_reg("ar1", n)
        cpu.set_reg("ar0", RAM0_START)
        cpu.set_reg("ar2", RAM1_START)
        for a in range(RAM0_START, RAM0_START + n + 2048, 1024):
            if cpu.bus.region_at(a).lazy:
                cpu.bus.poke(a, 0)                        # allocate: plain RAM fast path
    else:
        cpu = _machine(FLOAT_LOOP, timing, wait_states, core)
        cpu.set_reg("rc", n)
        cpu.set_reg("ar4", RAM0_START)
        cpu.set_reg("ar5", RAM1_START)
        for k in range(4):
            cpu.bus.poke(RAM0_START + k, 0x00400000)      # 1.5
            cpu.bus.poke(RAM1_START + k, 0xFF000000)      # 0.5
    return cpu


def measure(kind: str, n: int, timing: bool = False, wait_states: int = 0,
            core: str | None = None) -> tuple[float, int]:
    """(M instructions/s, instructions) of one run of loop `kind` with `n` iterations."""
    cpu = kernel(kind, n, timing, wait_states, core)
    t0 = time.perf_counter()
    reason = cpu.run(None)
    dt = time.perf_counter() - t0
    if reason != "idle":
        raise RuntimeError(f"bench loop {kind} stopped: {reason}")
    return cpu.instructions / dt / 1e6, cpu.instructions


#: the host reference: a plain Python loop of this many steps, timed (median of 5) beside the
#: kernels, a gauge of the host's speed when they were measured (this kind of machine's speed
#: varies by up to half; the gauge follows the load fully and the machine's speed levels only
#: in part, so figures of different days are compared with care)
HOST_REFERENCE_STEPS = 10_000_000


def host_reference_ms() -> float:
    """Milliseconds this host takes for sum(range(HOST_REFERENCE_STEPS)) (median of 5)."""
    times = []
    for _ in range(5):
        t0 = time.perf_counter()
        sum(range(HOST_REFERENCE_STEPS))
        times.append(time.perf_counter() - t0)
    return statistics.median(times) * 1e3


def main(argv: list[str]) -> int:
    from .core import CoreError, add_option, choose
    p = argparse.ArgumentParser(prog="python -m emulator bench")
    add_option(p)
    p.add_argument("--runs", type=int, default=5)
    p.add_argument("--iterations", type=int, default=None,
                   help="integer-loop iterations per run (the float loop's RC is a sixth, the "
                        "external-memory one's a quarter; default: "
                        + ", ".join(f"{n:,} on the {c} core" for c, n in DEFAULT_ITERATIONS.items())
                        + ")")
    p.add_argument("--timing", choices=("off", "on", "both"), default="both",
                   help="without the timing model, with it, or both (default)")
    args = p.parse_args(argv)
    try:
        core = choose(args.core)
    except CoreError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.iterations is None:
        args.iterations = DEFAULT_ITERATIONS[core]
    if not 1 <= args.runs <= MAX_RUNS or not 6 <= args.iterations <= MAX_ITERATIONS:
        print(f"error: bench: --runs must be 1..{MAX_RUNS} and --iterations 6..{MAX_ITERATIONS:,}",
              file=sys.stderr)
        return 2
    from .core import announce
    announce()
    print(f"host reference: sum(range({HOST_REFERENCE_STEPS:,})) in {host_reference_ms():.0f} ms "
          f"(median of 5: the host's speed when these were measured)")
    print(f"CPU kernels on the {core} core:")
    cases = []
    for kind, label in (("int", "integer/AR loop"), ("float", "float MAC loop (MPYF3||ADDF3)")):
        if args.timing in ("off", "both"):
            cases.append((kind, label, False, 0))
        if args.timing in ("on", "both"):
            cases.append((kind, label + ", timed", True, 0))
    if args.timing in ("on", "both"):
        cases.append(("int", "integer/AR loop, timed ext2", True, 2))
    for kind, label, timing, waits in cases:
        rates = []
        count = 0
        for _ in range(max(1, args.runs)):
            n = args.iterations if kind == "int" else args.iterations // 6
            if waits:
                n //= 4
            rate, count = measure(kind, n, timing, waits, core)
            rates.append(rate)
        print(f"  {label:40s} {statistics.median(rates):6.2f} M instructions/s "
              f"(median of {len(rates)}, {count} instructions each)")
    return 0
