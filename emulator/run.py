"""`python -m emulator run`: run a program image.

  python -m emulator run --bare IMAGE [--entry ADDR] [--max-cycles N] [--json] [--trace FILE]
                         [--break ADDR]... [--format coff|hex|bin] [--base ADDR] [--clkin HZ]
                         [--mode microprocessor|bootloader] [--unmapped error|warn|ignore]
                         [--clock MHZ] [--trace-cycles FILE] [--external] [--wait-states N]
                         [--no-timing] [--core c|python]
  python -m emulator run [--board FILE] [--image FILE | --firmware SRC.asm] [--trace FILE] ...
                         (the board runner; without --bare, no arguments included)

Bare mode: flat 16M-word zero-wait RAM around the C31's own internal RAM and peripherals, no
board.  The image is loaded (any format `emulator.imagefile.load_image` reads) and the CPU starts at
--entry (an address or a symbol of the image) or, without it, at the reset vector (word 0) when
the image loads address 0, else at the image's entry point.  The run ends when the CPU executes
IDLE with IE = 0 ("idle", exit status 0), an illegal instruction ("illegal"), a breakpoint
("break"), SWI ("swi"), a bus error ("bus-error") or at the cycle limit ("max-cycles"); every
reason but "idle" exits with status 1.  Usage and file errors print one message and exit 2.

--json prints one JSON object (registers as hex strings, R0f..R7f as numbers, counters, the halt
reason and, for "illegal", its address, word and reason); otherwise a readable dump.
--trace FILE writes one line per executed instruction: cycle, address, word, disassembly, the
registers it changed and its cycles (interrupts taken are logged too).

Timing (docs/timing.md): cycles are the timing model's (pipeline conflicts, wait states,
cache) unless --no-timing (the table's base cycles).  The flat RAM is ideal memory (zero wait,
conflict-free); --external puts it on the primary bus, --wait-states N gives it N RDY wait states
(implies --external; the run starts with SWW = 00, see BARE_BUS_CONTROL).  --clock MHZ sets CLKIN
(33.333 default; one cycle is two CLKIN periods; --clkin HZ is the same in Hz).
--trace-cycles FILE writes one line per instruction: cycle, address, text, cycles and the stalls
with their causes (`+2 register conflict AR1`, `+3 wait`, `+1 memory conflict`, `cache hit`).
The end-of-run summary gives the cycles by cause (base, branch, register, memory, wait, DMA),
the cycles and the microseconds.

--core c|python chooses the CPU core (emulator.core: default $EMULATOR_CORE, else the compiled
core when it is built; both give the same bytes).

Board mode (every invocation without --bare, `python -m emulator run` alone included) is
implemented by `frontend.board_run.main(argv)` (another part of the project); this module only
dispatches to it.
"""
from __future__ import annotations

import argparse
import importlib
import json
import sys

from . import fpu
from .bus import Bus, BusError, UNMAPPED_POLICIES, map_flat_ram
from .cpu import CPU, MODES
from .core import CoreError, add_option as add_core_option, choose as choose_core
from .image import FORMATS, ImageError
from .imagefile import load_image
from .onchip import BUS_CONTROL, BUS_CONTROL_RESET, SWW_MASK, SWW_SHIFT
from .timing import ALL_CAUSES as SUMMARY_CAUSES, TimingModel, TimingSettings
from .isa import REG_NAMES
from .sched import Scheduler

#: default cycle limit of a bare run (10 M cycles = 0.6 s of a 33 MHz C31)
DEFAULT_MAX_CYCLES = 10_000_000
#: default CLKIN (TMS320C31-33: 33.333 MHz; one instruction cycle is two CLKIN periods)
DEFAULT_CLKIN_HZ = 33_333_333
CLKIN_PER_CYCLE = 2            # SPRU031 / data sheet: H1 = CLKIN / 2
#: CLKIN the C31's speed grades run at: up to 60 MHz (TMS320C31-60, the fastest of -33/-40/-50/-60;
#: SPRS035).  The lower bound is our choice: 1 MHz, 33 times slower than the paper's board (the
#: data sheet's longest CLKIN period was not at hand); it catches an MHz/Hz mix-up either way.
CLKIN_MIN_HZ = 1e6
CLKIN_MAX_HZ = 60e6


def clkin_problem(hz) -> str | None:
    """Why `hz` cannot be CLKIN (not a finite number, outside the parts' range), or None."""
    if not isinstance(hz, (int, float)) or hz != hz or hz in (float("inf"), float("-inf")):
        return f"{hz!r} is not a frequency"
    if not CLKIN_MIN_HZ <= hz <= CLKIN_MAX_HZ:
        return (f"{hz / 1e6:g} MHz is outside what C31 parts run at ({CLKIN_MIN_HZ / 1e6:g} to "
                f"{CLKIN_MAX_HZ / 1e6:g} MHz)")
    return None
BOARD_RUNNER = "frontend.board_run"
#: bare runs charge the timing model's cycles; --no-timing gives the table's base cycles
BARE_TIMING = True
#: A bare run starts with SWW = 00 in the primary bus control register (wait states from the
#: region's RDY alone), so `--wait-states N` is what each flat access takes.  Chosen: the chip's
#: reset value 0x10F8 (SWW 11, WTCNT 7, SPRU031 9) would put at least 7 wait states on every
#: external access of a bare run; a program may still write 0x808064 itself.
BARE_BUS_CONTROL = BUS_CONTROL_RESET & ~(SWW_MASK << SWW_SHIFT)


class RunError(Exception):
    """A bad argument or input file for `run`; the message says which and why."""


def _int(text: str, what: str) -> int:
    try:
        return int(text, 0)
    except ValueError:
        raise RunError(f"{what}: {text!r} is not a number (use 123 or 0x7B)") from None


def _address(text: str, image, what: str) -> int:
    if image is not None and text in image.symbols:
        return image.symbols[text].value & 0xFFFFFF
    try:
        v = int(text, 0)
    except ValueError:
        raise RunError(f"{what}: {text!r} is neither an address nor a symbol of the image") \
            from None
    if not 0 <= v <= 0xFFFFFF:
        raise RunError(f"{what}: 0x{v:x} is outside the 24-bit address space")
    return v


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="python -m emulator run", add_help=True,
                                description="Run a C31 program image.")
    p.add_argument("--bare", metavar="IMAGE", help="run IMAGE on flat memory (no board)")
    p.add_argument("--board", metavar="BOARD.toml", help="run on a board (board runner)")
    p.add_argument("--entry", metavar="ADDR", help="start address or symbol")
    p.add_argument("--max-cycles", metavar="N", default=str(DEFAULT_MAX_CYCLES))
    p.add_argument("--json", action="store_true", help="print the final state as JSON")
    p.add_argument("--trace", metavar="FILE", help="log every executed instruction to FILE")
    p.add_argument("--break", dest="breaks", metavar="ADDR", action="append", default=[],
                   help="stop at ADDR (repeatable)")
    p.add_argument("--format", choices=FORMATS, help="image format (default: detected)")
    p.add_argument("--base", metavar="ADDR", help="load address of a raw binary image")
    p.add_argument("--clkin", metavar="HZ", default=None, help="CLKIN in Hz")
    p.add_argument("--clock", metavar="MHZ", default=None,
                   help=f"CLKIN in MHz (default {DEFAULT_CLKIN_HZ / 1e6:.3f})")
    p.add_argument("--trace-cycles", metavar="FILE",
                   help="one line per instruction: address, text, cycles, stalls and causes")
    p.add_argument("--external", action="store_true",
                   help="flat memory on the external bus (default: ideal memory)")
    p.add_argument("--wait-states", metavar="N", default=None,
                   help="RDY wait states of the flat memory (implies --external)")
    p.add_argument("--no-timing", action="store_true",
                   help="count the instruction table's base cycles only")
    p.add_argument("--mode", choices=MODES, default="microprocessor")
    p.add_argument("--unmapped", choices=UNMAPPED_POLICIES, default="error")
    add_core_option(p)
    return p


class _ArgError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _ArgError(message)


def main(argv: list[str]) -> int:
    # everything but --bare (no arguments included: the default board run) is the board runner
    if "--bare" not in argv:
        try:
            board = importlib.import_module(BOARD_RUNNER)
        except ImportError:
            print(f"error: board mode is not available ({BOARD_RUNNER} missing)", file=sys.stderr)
            return 2
        return int(board.main(argv) or 0)
    parser = _parser()
    parser.__class__ = _Parser
    try:
        args = parser.parse_args(argv)
    except _ArgError as e:
        print(f"error: run: {e}", file=sys.stderr)
        return 2
    if not args.bare:
        print("error: run: give --bare IMAGE (or --board BOARD.toml)", file=sys.stderr)
        return 2
    try:
        return run_bare(args)
    except (RunError, ImageError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2


def build_bare(clkin_hz: float = DEFAULT_CLKIN_HZ, mode: str = "microprocessor",
               unmapped: str = "error", timing: bool = False, external: bool = False,
               wait_states: int = 0, settings=None, core: str | None = None):
    """A bare machine: (bus, scheduler, cpu) with flat RAM around the chip's own regions.
    `timing`: charge the timing model's cycles instead of the table's base cycles.
    The flat RAM is ideal memory unless `external` (then on the primary bus with `wait_states`
    RDY wait states; see BARE_BUS_CONTROL).  `core`: emulator.core.resolve's choice."""
    from .core import make_cpu
    bus = Bus(unmapped=unmapped)
    sched = Scheduler(clkin_hz / CLKIN_PER_CYCLE)
    cpu = make_cpu(bus, sched, mode=mode, core=core)
    sched = cpu.sched                   # the compiled core brings its own event queue
    map_flat_ram(bus, wait_states=wait_states, external=external or wait_states > 0)
    if timing:
        cpu.timing = TimingModel(settings or TimingSettings())
    return bus, sched, cpu


def bare_reset(cpu) -> None:
    """Reset a bare machine: the CPU's reset, then BARE_BUS_CONTROL in 0x808064."""
    cpu.reset()
    if cpu.periph is not None:
        cpu.periph.write(BUS_CONTROL, BARE_BUS_CONTROL)


def load_into(bus: Bus, image) -> None:
    for s in image.sections:
        if s.bss:
            continue
        try:
            bus.load(s.address, s.words)
        except BusError as e:
            raise RunError(f"{image.source}: section {s.name}: {e}") from None


def run_bare(args) -> int:
    base = _int(args.base, "--base") if args.base else None
    image = load_image(args.bare, fmt=args.format, base=base)
    max_cycles = _int(args.max_cycles, "--max-cycles")
    if max_cycles < 0:
        raise RunError("--max-cycles must not be negative")
    clkin = _clock(args)
    waits = 0
    if args.wait_states is not None:
        waits = _int(args.wait_states, "--wait-states")
        if not 0 <= waits <= MAX_WAIT_STATES:
            raise RunError(f"--wait-states must be 0..{MAX_WAIT_STATES}, not {waits}")
    timing = BARE_TIMING and not args.no_timing
    if args.trace_cycles and not timing:
        raise RunError("--trace-cycles needs the timing model (drop --no-timing)")
    settings = TimingSettings(notes=bool(args.trace_cycles))
    try:
        core = choose_core(args.core)
    except CoreError as e:
        raise RunError(str(e)) from None
    bus, sched, cpu = build_bare(clkin, args.mode, args.unmapped, timing=timing,
                                 external=args.external or args.wait_states is not None,
                                 wait_states=waits, settings=settings, core=core)
    load_into(bus, image)
    bare_reset(cpu)
    from .core import announce
    announce()
    if args.entry is not None:
        cpu.pc = _address(args.entry, image, "--entry")
    elif not any(s.address == 0 and not s.bss for s in image.sections) and image.entry is not None:
        cpu.pc = image.entry & 0xFFFFFF
    for b in args.breaks:
        cpu.breakpoints.add(_address(b, image, "--break"))
    tracer = None
    if args.trace:
        try:
            tracer = Tracer(open(args.trace, "w"), cpu)
        except OSError as e:
            raise RunError(f"--trace {args.trace}: {e.strerror}") from None
        cpu.observe(tracer)
    ctracer = None
    if args.trace_cycles:
        try:
            ctracer = CycleTracer(open(args.trace_cycles, "w"), cpu)
        except OSError as e:
            raise RunError(f"--trace-cycles {args.trace_cycles}: {e.strerror}") from None
        cpu.observe(ctracer)
    try:
        reason = cpu.run(max_cycles) or "max-cycles"
    finally:
        if tracer:
            tracer.close()
        if ctracer:
            ctracer.close()
    state = final_state(cpu, reason, clkin)
    if args.json:
        print(json.dumps(state))
    else:
        print(dump_text(state, cpu))
    return 0 if reason == "idle" else 1


#: largest --wait-states accepted (a sanity bound on user input; RDY can hold off any number)
MAX_WAIT_STATES = 1000


def _clock(args) -> float:
    """CLKIN in Hz from --clock MHZ or --clkin HZ (not both)."""
    if args.clock is not None and args.clkin is not None:
        raise RunError("give --clock MHZ or --clkin HZ, not both")
    if args.clock is not None:
        try:
            hz = float(args.clock) * 1e6
        except ValueError:
            raise RunError(f"--clock: {args.clock!r} is not a number of MHz (e.g. 33.333)") \
                from None
    elif args.clkin is not None:
        hz = float(_int(args.clkin, "--clkin"))
    else:
        hz = float(DEFAULT_CLKIN_HZ)
    problem = clkin_problem(hz)
    if problem:
        raise RunError(f"{'--clock' if args.clock is not None else '--clkin'}: {problem}")
    return hz


def cause_summary(cpu: CPU) -> dict | None:
    """Cycles by cause of a timed run (the model's totals, in CAUSES order), or None."""
    if cpu.timing is None:
        return None
    return {k: cpu.timing.totals.get(k, 0) for k in SUMMARY_CAUSES}


def _r40(v: int) -> str:
    return f"0x{(v >> 32) & 0xFF:02x}{v & 0xFFFFFFFF:08x}"


def final_state(cpu: CPU, reason: str, clkin_hz: float = DEFAULT_CLKIN_HZ) -> dict:
    r = cpu.r
    out = {}
    for i in range(8):
        out[f"R{i}"] = _r40(r[i])
    for i in range(8):
        out[f"R{i}f"] = fpu.ext_to_double(r[i])
    for n in range(8, len(REG_NAMES)):
        out[REG_NAMES[n].upper()] = f"0x{r[n] & 0xFFFFFFFF:08x}"
    out["PC"] = f"0x{cpu.pc:08x}"
    out["cycles"] = cpu.cycles
    out["instructions"] = cpu.instructions
    out["microseconds"] = cpu.cycles * CLKIN_PER_CYCLE / clkin_hz * 1e6
    out["halt_reason"] = reason
    causes = cause_summary(cpu)
    if causes is not None:
        out["causes"] = causes
    if cpu.last_halt and cpu.last_halt[0] == reason:
        _, detail, pc, word = cpu.last_halt
        if reason == "illegal":
            from .decode import decode
            out["address"] = f"0x{pc:08x}"
            out["word"] = f"0x{word:08x}"
            out["reason"] = decode(word, pc).illegal or detail
        elif detail:
            out["reason"] = detail
    if cpu.violations:
        out["violations"] = list(cpu.violations)
    return out


def dump_text(state: dict, cpu: CPU) -> str:
    lines = [f"halt: {state['halt_reason']}" + (f" ({state['reason']})" if "reason" in state
                                                  else "")]
    if "address" in state:
        lines.append(f"  at {state['address']} word {state['word']}")
    lines.append(f"cycles {state['cycles']}  instructions {state['instructions']}  "
                 f"({state['microseconds']:.3f} us)  PC {state['PC']}")
    for i in range(8):
        lines.append(f"  R{i} {state[f'R{i}']}  ({state[f'R{i}f']:.9g})    "
                     f"AR{i} {state[f'AR{i}']}")
    names = ["DP", "IR0", "IR1", "BK", "SP", "ST", "IE", "IF", "IOF", "RS", "RE", "RC"]
    for k in range(0, len(names), 4):
        lines.append("  " + "  ".join(f"{n:>3} {state[n]}" for n in names[k:k + 4]))
    if "causes" in state:
        lines.append("cycles by cause: " + "  ".join(f"{k} {v}" for k, v in
                                                    state["causes"].items()))
    for v in state.get("violations", []):
        lines.append(f"violation: {v}")
    return "\n".join(lines)


class Tracer:
    """Observer writing one line per executed instruction (and per interrupt taken)."""

    def __init__(self, fh, cpu: CPU):
        from .disasm import text
        self.fh = fh
        self.cpu = cpu
        self._text = text
        self.prev = list(cpu.r)
        self.start = cpu.cycles

    def __call__(self, event, *info):
        if event == "exec":
            pc, d, cycles = info
            r = self.cpu.r
            changed = [f"{REG_NAMES[i]}={_r40(v) if i < 8 else f'0x{v:08x}'}"
                       for i, (v, old) in enumerate(zip(r, self.prev)) if v != old]
            self.prev = list(r)
            txt = self._text(d) if d is not None and d.form is not None else ".word"
            self.fh.write(f"{self.cpu.cycles - cycles:>10}  {pc:06x}  {d.word:08x}  {txt:<36} "
                          f"{' '.join(changed)}  +{cycles}\n")
        elif event == "interrupt":
            bit, vec = info
            self.fh.write(f"{self.cpu.cycles:>10}  interrupt IF bit {bit} -> 0x{vec:06x}\n")

    def close(self):
        self.fh.close()


class CycleTracer:
    """Observer for --trace-cycles: one line per instruction (cycle, address, text, cycles, the
    stalls with their causes from the model's notes) and per interrupt taken."""

    def __init__(self, fh, cpu: CPU):
        from .disasm import text
        self.fh = fh
        self.cpu = cpu
        self._text = text

    def __call__(self, event, *info):
        if event == "exec":
            pc, d, cycles = info
            txt = self._text(d) if d is not None and d.form is not None else ".word"
            notes = " ".join(self.cpu.timing.last_notes) if self.cpu.timing else ""
            self.fh.write(f"{self.cpu.cycles - cycles:>10}  {pc:06x}  {txt:<36} {cycles:>3}"
                          f"{'  ' + notes if notes else ''}\n")
        elif event == "interrupt":
            bit, vec = info
            notes = " ".join(self.cpu.timing.last_notes) if self.cpu.timing else ""
            self.fh.write(f"{self.cpu.cycles:>10}  interrupt IF bit {bit} -> 0x{vec:06x}"
                          f"{'  ' + notes if notes else ''}\n")

    def close(self):
        self.fh.close()
