"""The debugger: firmware on the board (or a bare program) stopped, looked at, changed, resumed.

    python -m emulator debug [--board FILE] [--image FILE | --firmware SRC] [--trace FILE]
                             [--bare IMAGE] [--compass on|off] [--estimator paper|enhanced]
                             [--core c|python] [--snapshot-memory MB]
                             [-x FILE] [--batch]

An interactive command line in gdb's words (`help` lists them), with line editing and history
(readline) on a terminal; `-x FILE` reads commands from a file first, `--batch` exits after them
(scripts, tests).  The same as a Python API, `Session`, on which the command line is a thin
layer:

    s = Session(trace="traces/standard/robot.csv.gz")     # the paper's board and firmware
    s.break_at("isr_tick")                               # a label, an address, "if EXPR"
    stop = s.cont()                                      # Stop(reason, pc, cycle, detail)
    s.reg("r0"), s.mem(s.symbol("codes"), 6), s.devices()["adc"]
    s.watch("adc.data", "read"); s.cont()                # device registers by name
    s.stepi(10); s.next(); s.finish(); s.run_to(seconds=5.0); s.run_to(tick=450)
    s.reverse_stepi(1000); s.reverse_continue(); s.goto(seconds=1.0)   # back: run again
    s.evaluate("r0 + [codes] * 2"), s.set("ar0", 0x809800), s.state_hash()

What a stop means (our choices, after gdb): a breakpoint stops before the instruction at its
address runs; a watchpoint stops after the instruction that made the access (its PC is the next
instruction's); stepping runs whole instructions, with the interrupts the CPU takes in between
(the ISR's first instruction is a step of its own), and the board's devices advance with the
CPU's cycles.  Debugging does not change what the firmware sees: a run with breakpoints that
continues to the end gives the same serial bytes and cycles as a run without (tested).

Going back (reverse_stepi, reverse_continue, goto to an earlier time) puts back the nearest
snapshot of the whole board at or before the point wanted (emulator/snapshot.py: the compiled
machine's bytes, every Python device, host end, compass, scheduler entry and violation) and runs
forward from it to the instruction count (and cycle): the emulator is deterministic, so it is
the state reached going forward (tested: a hash of the whole machine).  Snapshots are taken at
reset, every SNAPSHOT_EVERY_S of emulated time while running and at each breakpoint or
watchpoint stop; when they hold more than the session's budget (SNAPSHOT_BUDGET_MB, or
`--snapshot-memory MB`), every other one of the older half is dropped, so a session on a
3-hour trace stays within it and going back costs at most a replay of the gap between two.
`state()` and `restore(snap)` take and put back one by hand.

Symbols are the image's (COFF symbol table or the assembler's map).  Device registers are the
board file's (`uart1.data`, `uart1.control`, with `uart1.status` another name for the 8251A's
control address, C/D = 1 reads the status), and the chip's own: `timer0.control` (0x808020),
`timer0.counter` (0x808024), `timer0.period` (0x808028), the same for timer1 at 0x808030, and
`bus.control` (0x808064).

Bad input (an unknown command, label, register or device register, an expression error naming
its column) prints one line and the prompt comes back; nothing raises out of a command.
"""
from __future__ import annotations

import argparse
import ast
import hashlib
import sys
from dataclasses import dataclass

from emulator import fpu
from emulator.cpu import (INT_VECTOR_BASE, INTERRUPT_NAMES, ST_C, ST_CC, ST_CE, ST_CF, ST_GIE, ST_LUF, ST_LV, ST_N,
                  ST_OVM, ST_RM, ST_UF, ST_V, ST_Z, TINT0)
from emulator.isa import REG_NAMES
from emulator.onchip import BUS_CONTROL, TIMER_BASES, TIMER_COUNTER, TIMER_GCR, TIMER_PERIOD
from firmware.constants import ESTIMATORS

#: ST flags as `info registers` spells them (SPRU031 3.1.7)
ST_FLAGS = (("C", ST_C), ("V", ST_V), ("Z", ST_Z), ("N", ST_N), ("UF", ST_UF), ("LV", ST_LV),
            ("LUF", ST_LUF), ("OVM", ST_OVM), ("RM", ST_RM), ("CF", ST_CF), ("CE", ST_CE),
            ("CC", ST_CC), ("GIE", ST_GIE))
#: the chip's own registers by name (emulator/onchip.py's map: the timers, bus control)
CHIP_REGISTERS = {**{f"timer{n}.{role}": base + off for n, base in enumerate(TIMER_BASES)
                     for role, off in (("control", TIMER_GCR), ("counter", TIMER_COUNTER),
                                       ("period", TIMER_PERIOD))},
                  "bus.control": BUS_CONTROL}
#: the TINT0 vector's word in microprocessor mode (emulator/cpu.py: the vector of bit b)
TINT0_VECTOR = INT_VECTOR_BASE + TINT0
#: a continue with nothing to stop it runs to the trace's end (board) or this many cycles (bare)
BARE_MAX_CYCLES = 100_000_000
#: going back: a snapshot every this many emulated seconds while running (our choice: about
#: 20 ms of replay on the compiled core, a few milliseconds to take)
SNAPSHOT_EVERY_S = 1.0
#: the snapshots' memory budget (our choice); older ones are thinned out beyond it
SNAPSHOT_BUDGET_MB = 256
#: interrupt entries kept for backtrace (nested deeper than this: the innermost)
IRQ_FRAMES_KEPT = 64
#: the CALL forms (next steps over them) and the returns (finish runs to one)
CALLS = ("call", "call{c}", "trap{c}")


class DebugError(Exception):
    """A bad command, name or expression: the message is the one line the user sees."""


@dataclass
class Stop:
    """Why the CPU stopped: "breakpoint", "watchpoint", "step", "finish", "time", "tick",
    "end" (the trace's end or the cycle limit), or the CPU's halt ("idle", "illegal", ...)."""
    reason: str
    pc: int
    cycle: int
    detail: str = ""

    def __str__(self) -> str:
        return f"{self.reason} at 0x{self.pc:06X}, cycle {self.cycle:,}" + \
            (f": {self.detail}" if self.detail else "")


@dataclass
class Breakpoint:
    number: int
    address: int
    condition: str | None = None
    temporary: bool = False
    hits: int = 0


@dataclass
class Watchpoint:
    number: int
    address: int
    kind: str                   # "write", "read", "access"
    label: str
    hits: int = 0


@dataclass
class _Access:
    kind: str
    address: int
    value: int


class Session:
    """One debugging session (module docstring).  board/image/firmware/trace as
    `python -m emulator run`; bare: an image run on the bare machine instead of the board."""

    def __init__(self, board=None, image=None, firmware=None, trace=None, bare=None,
                 compass=None, core=None, defines=None, snapshot_mb: float = SNAPSHOT_BUDGET_MB,
                 estimator: str | None = None):
        if not snapshot_mb > 0:
            raise DebugError(f"--snapshot-memory: {snapshot_mb!r} MB: more than 0, please")
        self.snapshot_budget = int(snapshot_mb * 1e6)
        #: (instructions, cycle) of every breakpoint or watchpoint stop, for reverse-continue
        self.hits: list[tuple[int, int]] = []
        self.bare = bare is not None
        if self.bare:
            from emulator.imagefile import load_image
            from emulator.run import bare_reset, build_bare, load_into
            self.image = load_image(bare)
            self.bus, self.sched, self.cpu = build_bare(timing=True, core=core)
            load_into(self.bus, self.image)
            bare_reset(self.cpu)
            self.board = None
            self.end_cycle = BARE_MAX_CYCLES
            self.spec = None
        else:
            from peripherals.board import Board, BoardError

            from .board_run import BoardRunError, board_spec, load_program
            ns = argparse.Namespace(image=image, firmware=firmware, define=list(defines or []),
                                    board=board, estimator=estimator,
                                    format=None, base=None)
            try:
                self.spec = board_spec(board, None)
                self.image = load_program(ns, self.spec)
                if trace is None:
                    import traces
                    trace = traces.DEFAULT_TRACE
                # no conversion log: the converter's last word is its state (info devices), and
                # a log would grow every snapshot on a long trace
                self.board = Board(self.spec, trace=trace, core=core, compass=compass,
                                   log_conversions=False)
                self.board.load(self.image)
                self.board.reset()
            except (BoardError, BoardRunError) as e:
                raise DebugError(str(e)) from None
            self.cpu, self.bus, self.sched = self.board.cpu, self.board.bus, self.board.sched
            dur = self.board.trace.duration if self.board.trace is not None else 1.0
            self.end_cycle = self.sched.cycles(dur)
        self.symbols = {s.name: s.value for s in self.image.symbols.values()}
        self._by_address: dict[int, str] = {}          # labels of sections, not .set numbers
        for sym in sorted(self.image.symbols.values(), key=lambda x: x.name):
            if sym.section is not None:
                self._by_address.setdefault(sym.value, sym.name)
        self.breakpoints: dict[int, Breakpoint] = {}
        self.watchpoints: dict[int, Watchpoint] = {}
        self.displays: list[str] = []
        self._next_number = 1
        self._hit: _Access | None = None
        self._watching = False
        self._last_stop_cycle = self.cpu.cycles
        self._last_stop_instructions = self.cpu.instructions
        self._run_cycles = self._run_instructions = 0
        #: ticks: arrivals at the TINT0 routine's first instruction (an internal breakpoint
        #: there counts them; nothing else jumps to it), and the cycle of the last one
        self._vec = self.bus.peek(TINT0_VECTOR) & 0xFFFFFF or None
        #: every interrupt vector's target (microprocessor mode: the words at 0x000001 on)
        self._vectors: dict[int, str] = {}
        for bit, name in sorted(INTERRUPT_NAMES.items()):
            target = self.bus.peek(INT_VECTOR_BASE + bit) & 0xFFFFFF
            if target and any(sec.address <= target < sec.address + len(sec.words)
                              for sec in self.image.sections if not sec.bss):
                self._vectors[target] = (self._vectors[target] + "/" + name
                                         if target in self._vectors else name)
        #: (stack slot, return address, interrupt names) of the entries still on the stack
        self._irq_frames: list[tuple[int, int, str]] = []
        self.ticks = 0
        self.tick_cycle = None
        self._sync_breakpoints()
        #: the state reachable from these is the machine's (emulator/snapshot.py)
        self._roots = (self.board,) if self.board is not None else (self.cpu, self.bus,
                                                                    self.sched)
        self.snapshot_every = max(1, int(SNAPSHOT_EVERY_S * self.sched.clock_hz))
        self.snapshots: list = []            # by (instructions, cycle)
        self.snapshots_dropped = 0
        self._last_snapshot_cycle = self.cpu.cycles
        self._snapshot()

    # -- names ----------------------------------------------------------------------------------
    def symbol(self, name: str) -> int:
        try:
            return self.symbols[name]
        except KeyError:
            raise DebugError(f"no symbol {name!r} in {self.image.source}") from None

    def label_of(self, address: int) -> str | None:
        """`name` or `name+off` for an address at or after a code or data label."""
        best = None
        for a, n in self._by_address.items():
            if a <= address and address - a < 0x400 and (best is None or a > best[0]):
                best = (a, n)
        if best is None:
            return None
        return best[1] if best[0] == address else f"{best[1]}+{address - best[0]}"

    def register_address(self, name: str) -> int:
        """A device register by name: the board file's, or the chip's own."""
        key = name.lower()
        if key in CHIP_REGISTERS:
            return CHIP_REGISTERS[key]
        if self.spec is not None:
            dev, _, role = key.partition(".")
            d = self.spec.devices.get(dev)
            if d is not None:
                if role == "status" and d.kind == "usart8251":
                    role = "control"           # 8251A data sheet: a read with C/D = 1 is status
                if role in d.registers:
                    return d.registers[role]
                raise DebugError(f"device {dev} has no register {role!r} (it has "
                                 f"{', '.join(d.registers)})")
        known = sorted(CHIP_REGISTERS) + ([f"{d.name}.{r}" for d in self.spec.devices.values()
                                           for r in d.registers] if self.spec else [])
        raise DebugError(f"no device register {name!r} (known: {', '.join(known)})")

    def address(self, text: str) -> int:
        """An address: an expression (numbers, labels, registers, [memory]) or a device
        register name."""
        t = text.strip()
        if "." in t and t.split(".")[0].isidentifier() and t.replace(".", "").replace(
                "_", "").isalnum():
            return self.register_address(t)
        v = self.evaluate(t)
        if not isinstance(v, int):
            raise DebugError(f"{text!r} is not an address")
        return v & 0xFFFFFF

    # -- registers and memory -------------------------------------------------------------------
    def reg(self, name: str) -> int:
        n = name.lower()
        if n == "pc":
            return self.cpu.pc
        if n not in REG_NAMES:
            raise DebugError(f"no register {name!r} (R0-R7, AR0-AR7, DP, IR0, IR1, BK, SP, ST, "
                             f"IE, IF, IOF, RS, RE, RC, PC)")
        return self.cpu.reg(n)

    def set(self, target: str, value) -> None:
        """`set REG|ADDRESS = VALUE`: a float value into R0-R7 is converted to the 40-bit
        extended format; into memory to the single 32-bit format."""
        t = target.strip()
        name = t.lower()
        if name == "pc":
            self.cpu.pc = int(value) & 0xFFFFFF
            return
        if name in REG_NAMES:
            if isinstance(value, float):
                if not name.startswith("r") or len(name) != 2:
                    raise DebugError(f"{target}: a float fits R0-R7 only")
                value = fpu.double_to_ext(value)
            self.cpu.set_reg(name, int(value))
            return
        if t.startswith("[") and t.endswith("]"):
            t = t[1:-1]
        a = self.address(t)
        if isinstance(value, float):
            value = fpu.double_to_single(value)
        self.bus.poke(a, int(value) & 0xFFFFFFFF)

    def mem(self, address: int, count: int = 1) -> list[int]:
        return [self.bus.peek((address + k) & 0xFFFFFF) for k in range(count)]

    def registers(self) -> dict:
        out = {n: self.reg(n) for n in REG_NAMES}
        out["pc"] = self.cpu.pc
        return out

    # -- expressions ------------------------------------------------------------------------------
    def evaluate(self, text: str):
        """Integers (C-style 0x.., decimal), floats, registers, labels (their address), [ADDR]
        (the memory word), f(X) (X as a C3x float: a 40-bit register value or a 32-bit word),
        + - * / // % & | ^ << >> ~, comparisons, and/or/not, parentheses."""
        try:
            tree = ast.parse(text.strip(), mode="eval")
        except SyntaxError as e:
            raise DebugError(f"expression {text.strip()!r}: syntax error at column "
                             f"{(e.offset or 1)}") from None
        return self._eval(tree.body, text)

    def _eval(self, n, text):
        import operator as op
        bins = {ast.Add: op.add, ast.Sub: op.sub, ast.Mult: op.mul, ast.FloorDiv: op.floordiv,
                ast.Mod: op.mod, ast.BitAnd: op.and_, ast.BitOr: op.or_, ast.BitXor: op.xor,
                ast.LShift: op.lshift, ast.RShift: op.rshift, ast.Div: op.truediv}
        cmps = {ast.Eq: op.eq, ast.NotEq: op.ne, ast.Lt: op.lt, ast.LtE: op.le, ast.Gt: op.gt,
                ast.GtE: op.ge}

        def fail(msg):
            raise DebugError(f"expression {text.strip()!r}: {msg} at column "
                             f"{getattr(n, 'col_offset', 0) + 1}")
        if isinstance(n, ast.Constant) and isinstance(n.value, (int, float)) and \
                not isinstance(n.value, bool):
            return n.value
        if isinstance(n, ast.Name):
            name = n.id
            if name.lower() in REG_NAMES or name.lower() == "pc":
                return self.reg(name)
            if name in self.symbols:
                return self.symbols[name]
            fail(f"unknown name {name!r} (not a register or a symbol)")
        if isinstance(n, ast.List):
            if len(n.elts) != 1:
                fail("[ADDR] takes one address")
            return self.bus.peek(int(self._eval(n.elts[0], text)) & 0xFFFFFF)
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "f" and \
                len(n.args) == 1 and not n.keywords:
            v = int(self._eval(n.args[0], text))
            arg = n.args[0]
            if isinstance(arg, ast.Name) and arg.id.lower() in REG_NAMES[:8]:
                return fpu.ext_to_double(v)           # R0-R7: the 40-bit extended format
            return fpu.single_to_double(v & 0xFFFFFFFF)   # a word: the 32-bit format
        if isinstance(n, ast.BinOp) and type(n.op) in bins:
            a, b = self._eval(n.left, text), self._eval(n.right, text)
            try:
                return bins[type(n.op)](a, b)
            except (ZeroDivisionError, TypeError, ValueError) as e:
                fail(str(e))
        if isinstance(n, ast.UnaryOp):
            v = self._eval(n.operand, text)
            if isinstance(n.op, ast.USub):
                return -v
            if isinstance(n.op, ast.UAdd):
                return v
            if isinstance(n.op, ast.Invert) and isinstance(v, int):
                return ~v
            if isinstance(n.op, ast.Not):
                return int(not v)
        if isinstance(n, ast.Compare):
            left = self._eval(n.left, text)
            for o, c in zip(n.ops, n.comparators):
                right = self._eval(c, text)
                if type(o) not in cmps:
                    fail("unsupported comparison")
                if not cmps[type(o)](left, right):
                    return 0
                left = right
            return 1
        if isinstance(n, ast.BoolOp):
            vals = [self._eval(v, text) for v in n.values]
            return int(all(vals) if isinstance(n.op, ast.And) else any(vals))
        fail("unsupported")

    # -- breakpoints and watchpoints --------------------------------------------------------------
    def _number(self) -> int:
        k = self._next_number
        self._next_number += 1
        return k

    def break_at(self, where: str, condition: str | None = None, temporary: bool = False) -> int:
        a = self.address(where)
        if condition is not None:
            self.evaluate(condition)                      # a bad condition is refused now
        bp = Breakpoint(self._number(), a, condition, temporary)
        self.breakpoints[bp.number] = bp
        self._sync_breakpoints()
        return bp.number

    def watch(self, where: str, kind: str = "write") -> int:
        if kind not in ("write", "read", "access"):
            raise DebugError(f"watch kind {kind!r}: write, read or access")
        a = self.address(where)
        wp = Watchpoint(self._number(), a, kind, where)
        self.watchpoints[wp.number] = wp
        self._sync_watch()
        return wp.number

    def delete(self, number: int | None = None) -> None:
        if number is None:
            self.breakpoints.clear()
            self.watchpoints.clear()
        elif number in self.breakpoints:
            del self.breakpoints[number]
        elif number in self.watchpoints:
            del self.watchpoints[number]
        else:
            raise DebugError(f"no breakpoint or watchpoint number {number}")
        self._sync_breakpoints()
        self._sync_watch()

    def _sync_breakpoints(self) -> None:
        want = {bp.address for bp in self.breakpoints.values()} | set(self._vectors)
        have = set(self.cpu.breakpoints)
        for a in have - want:
            self.cpu.breakpoints.discard(a)
        for a in want - have:
            self.cpu.breakpoints.add(a)

    def _sync_watch(self) -> None:
        if self.watchpoints and not self._watching:
            self.cpu.observe(self._observer)
            self._watching = True
        elif not self.watchpoints and self._watching:
            self.cpu.unobserve(self._observer)
            self._watching = False

    def _observer(self, event, *info) -> None:
        if event not in ("read", "write") or self._hit is not None:
            return
        address, value = info[0] & 0xFFFFFF, info[1]
        for wp in self.watchpoints.values():
            if wp.address == address and (wp.kind == "access" or wp.kind == event):
                wp.hits += 1
                self._hit = _Access(event, address, value)
                self._hit_wp = wp
                self.cpu.request_stop("watch", f"{event} 0x{address:06X}")
                return

    # -- running ------------------------------------------------------------------------------------
    def _stop(self, reason: str, detail: str = "") -> Stop:
        """A stop; the cycles and instructions since the previous one are kept for `cycles`."""
        s = Stop(reason, self.cpu.pc, self.cpu.cycles, detail)
        if reason in ("breakpoint", "watchpoint"):
            hit = (self.cpu.instructions, self.cpu.cycles)
            if hit not in self.hits:
                self.hits.append(hit)
                self.hits.sort()
            self._snapshot()                   # reverse-continue comes back here at once
        self._run_cycles = self.cpu.cycles - self._last_stop_cycle
        self._run_instructions = self.cpu.instructions - self._last_stop_instructions
        self._last_stop_cycle = self.cpu.cycles
        self._last_stop_instructions = self.cpu.instructions
        return s

    def _raw_step(self) -> str | None:
        """One instruction (stepping over a breakpoint at the PC); the CPU's halt or None.  In
        IDLE time passes to the event that wakes the CPU, and the step is the first
        instruction of the interrupt's routine."""
        if self.board is not None:
            self.board.feed_compass(self.cpu.cycles / self.sched.clock_hz + 1.0)
        while self.cpu.idle:
            nxt = self.sched.next_cycle()
            if nxt >= self.end_cycle or nxt > self.cpu.cycles + BARE_MAX_CYCLES:
                return "idle"
            h = self._until(max(nxt, self.cpu.cycles + 1))
            if h is not None and h != "break":
                return h
            if not self.cpu.idle:
                self._arrival()
                break
        pc = self.cpu.pc
        lifted = pc in self.cpu.breakpoints
        if lifted:
            self.cpu.breakpoints.discard(pc)
        try:
            h = self.cpu.step()
        finally:
            if lifted:
                self.cpu.breakpoints.add(pc)
        if self.cpu.pc != pc:
            self._arrival()
        return h

    def _arrival(self) -> None:
        """If the CPU is at an interrupt routine's first instruction (an internal breakpoint
        at each vector's target stops it there): TINT0's counts a tick, and every one is kept
        for backtrace with the return address the entry pushed (SPRU031 3.6: PC onto the
        stack), until the stack is below it again."""
        pc = self.cpu.pc
        names = self._vectors.get(pc)
        if names is None:
            return
        if pc == self._vec:
            self.ticks += 1
            self.tick_cycle = self.cpu.cycles
        sp = self.reg("sp")
        live = [f for f in self._irq_frames
                if f[0] < sp and self.bus.peek(f[0]) & 0xFFFFFF == f[1]]
        live.append((sp, self.bus.peek(sp) & 0xFFFFFF, names))
        self._irq_frames = live[-IRQ_FRAMES_KEPT:]

    def _until(self, end_cycle: int) -> str | None:
        """Run to end_cycle or a halt of the CPU (its reason)."""
        if self.board is not None:
            return self.board.advance(end_cycle)
        if end_cycle > self.cpu.cycles:
            return self.cpu.run(end_cycle - self.cpu.cycles)
        return None

    def _go(self, end_cycle: int | None = None, extra=None) -> Stop:
        """Continue until a breakpoint (whose condition holds), a watchpoint, `extra(pc)` says
        stop, end_cycle, or a halt."""
        end = self.end_cycle if end_cycle is None else min(end_cycle, self.end_cycle)
        first = True
        while True:
            if first and self.cpu.pc in self.cpu.breakpoints:      # resume from a breakpoint
                h = self._raw_step()
                first = False
                r = self._after(h, extra)
                if r is not None:
                    return r
                continue
            first = False
            if self.cpu.cycles >= end:
                return self._stop("end" if end == self.end_cycle else "time")
            target = min(end, self._last_snapshot_cycle + self.snapshot_every)
            h = self._until(target)
            r = self._after(h, extra, at_breakpoint=h == "break")
            if r is not None:
                return r
            if h is None and target < end:
                self._snapshot()
                continue
            if h is None:
                return self._stop("end" if end == self.end_cycle else "time")

    def _after(self, halt, extra, at_breakpoint: bool = False) -> Stop | None:
        if self._hit is not None:
            hit, wp = self._hit, self._hit_wp
            self._hit = None
            return self._stop("watchpoint", f"{wp.number} ({wp.label}): {hit.kind} 0x"
                                            f"{hit.value & 0xFFFFFFFF:08X} at 0x{hit.address:06X}")
        pc = self.cpu.pc
        if at_breakpoint:
            self._arrival()
            for bp in sorted(self.breakpoints.values(), key=lambda b: b.number):
                if bp.address != pc:
                    continue
                if bp.condition is not None and not self.evaluate(bp.condition):
                    continue
                bp.hits += 1
                if bp.temporary:
                    self.delete(bp.number)
                return self._stop("breakpoint", f"{bp.number}" + (
                    f" ({self.label_of(pc)})" if self.label_of(pc) else ""))
            if extra is not None and extra(pc):
                return self._stop("finish")
            # a breakpoint whose condition is false, or an internal one: step over it
            h = self._raw_step()
            return self._after(h, extra) if h is not None else None
        if halt is not None and halt != "watch":
            detail = self.cpu.last_halt[1] if getattr(self.cpu, "last_halt", None) else ""
            return self._stop(halt, detail)
        return None

    # -- snapshots and going back (deterministic: forward again from the nearest snapshot) -------
    def state(self):
        """A snapshot of the whole machine now (restore() puts it back)."""
        from emulator.snapshot import take
        if self.board is not None:                # what the PCs received so far: read into
            for u in self.board.uarts.values():   # Python first (its chunks are shared by
                if hasattr(u.host, "collect"):     # every snapshot; the machine keeps the rest)
                    u.host.collect()
        return take(*self._roots, meta=(self.cpu.instructions, self.cpu.cycles, self.ticks,
                                        self.tick_cycle, id(self), tuple(self._irq_frames)))

    def restore(self, snap) -> None:
        """Put back a snapshot of this session's machine (state() or an automatic one): the
        breakpoints, watchpoints and displays stay as they are now."""
        from emulator.snapshot import Snapshot, restore
        if not isinstance(snap, Snapshot) or snap.meta is None or snap.meta[4] != id(self):
            raise DebugError("restore: not a snapshot of this session's machine")
        restore(snap)
        self.ticks, self.tick_cycle = snap.meta[2], snap.meta[3]
        self._irq_frames = list(snap.meta[5])
        self._hit = None

    def _snapshot(self) -> None:
        """An automatic snapshot (reset, every snapshot_every cycles, breakpoint stops); older
        ones thinned out beyond the budget (every other one of the older half; reset's stays)."""
        self._last_snapshot_cycle = self.cpu.cycles
        key = (self.cpu.instructions, self.cpu.cycles)
        import bisect
        keys = [sn.meta[:2] for sn in self.snapshots]
        i = bisect.bisect_left(keys, key)
        if i < len(keys) and keys[i] == key:
            return
        self.snapshots.insert(i, self.state())
        while sum(sn.nbytes for sn in self.snapshots) > self.snapshot_budget and \
                len(self.snapshots) > 2:
            half = self.snapshots[1:1 + max(1, (len(self.snapshots) - 1) // 2)]
            drop = {id(sn) for sn in half[::2]}
            self.snapshots = [sn for sn in self.snapshots if id(sn) not in drop]
            self.snapshots_dropped += len(drop)

    def _restore_nearest(self, instructions: int | None, cycle: int | None) -> None:
        best = self.snapshots[0]
        for sn in self.snapshots:
            n, c = sn.meta[:2]
            if (instructions is None or n <= instructions) and (cycle is None or c <= cycle):
                best = sn
        self.restore(best)

    def snapshot_info(self) -> dict:
        return {"count": len(self.snapshots), "bytes": sum(sn.nbytes for sn in self.snapshots),
                "budget": self.snapshot_budget, "dropped": self.snapshots_dropped,
                "oldest_cycle": self.snapshots[0].meta[1] if self.snapshots else None}

    def _replay_to(self, instructions: int | None = None, cycle: int | None = None) -> None:
        """From the nearest snapshot before it, run to an instruction count (exactly) or to a
        cycle, with no stop on the way (the watchpoints are off while replaying)."""
        saved = self.watchpoints
        self.watchpoints = {}
        self._sync_watch()
        self._restore_nearest(instructions, cycle)
        try:
            if cycle is not None and instructions is None:
                while self.cpu.cycles < cycle:
                    h = self._until(cycle)
                    if h == "break":
                        self._arrival()
                        h = self._raw_step()
                    if h is not None and h != "break":
                        break
                    if h is None and self.cpu.cycles >= cycle:
                        break
            if instructions is not None:
                while self.cpu.instructions < instructions:
                    left = instructions - self.cpu.instructions
                    if left > 64 and not self.cpu.idle:
                        # at most `left` instructions fit in `left` cycles
                        h = self._until(self.cpu.cycles + left)
                        if h == "break":
                            self._arrival()
                        if h is not None and h != "break":
                            break
                        if h == "break":
                            h = self._raw_step()
                    else:
                        h = self._raw_step()
                    if h is not None and h != "break":
                        break
            if cycle is not None and instructions is not None and self.cpu.cycles < cycle:
                self._until(cycle)             # the same instruction count, later (IDLE)
                if not self.cpu.idle:
                    self._arrival()
        finally:
            self.watchpoints = saved
            self._sync_watch()

    def reverse_stepi(self, n: int = 1) -> Stop:
        """Back n instructions (the machine run again from reset to that point)."""
        if n < 1:
            raise DebugError("reverse-stepi N: N >= 1")
        target = self.cpu.instructions - n
        if target < 0:
            raise DebugError(f"reverse-stepi {n}: only {self.cpu.instructions} instructions ran")
        self._replay_to(instructions=target)
        return self._stop("step")

    def reverse_continue(self) -> Stop:
        """Back to the previous breakpoint or watchpoint stop of this session."""
        now = self.cpu.instructions
        earlier = [h for h in self.hits if h[0] < now]
        if not earlier:
            raise DebugError("reverse-continue: no breakpoint or watchpoint stop before this one")
        self._replay_to(instructions=earlier[-1][0], cycle=earlier[-1][1])
        return self._stop("breakpoint")

    def goto(self, seconds: float | None = None, cycle: int | None = None) -> Stop:
        """To an emulated time or cycle, back or forward (back: run again from reset)."""
        if seconds is not None:
            cycle = self.sched.cycles(seconds) if self.board is not None else int(
                seconds * self.sched.clock_hz)
        if cycle is None:
            raise DebugError("goto: a time (s) or a cycle")
        if cycle < self.cpu.cycles:
            self._replay_to(cycle=cycle)
            return self._stop("time")
        return self.run_to(cycle=cycle)

    def cont(self) -> Stop:
        return self._go()

    def stepi(self, n: int = 1) -> Stop:
        if n < 1:
            raise DebugError("stepi N: N >= 1")
        for _ in range(n):
            h = self._raw_step()
            if self._hit is not None or h is not None:
                r = self._after(h if h != "break" else None, None)
                if r is not None:
                    return r
            if self.cpu.cycles >= self.end_cycle:
                return self._stop("end")
        return self._stop("step")

    def _decoded(self, address: int):
        from emulator.decode import decode
        return decode(self.bus.peek(address), address)

    def next(self) -> Stop:
        """One instruction, a CALL with everything it calls."""
        d = self._decoded(self.cpu.pc)
        if d.form is not None and d.form.name in CALLS:
            ret = self.cpu.pc + 1
            sp = self.reg("sp")
            return self._run_to_address(ret, lambda: self.reg("sp") == sp, "step")
        return self.stepi(1)

    def finish(self) -> Stop:
        """Run until the current routine returns: a called one to its caller, an interrupt
        routine to the code it interrupted (the innermost frame: the return address with the
        stack below its slot again)."""
        fr = self.frames()
        if not fr:
            raise DebugError("finish: not in a called or interrupt routine (no frame on the "
                             "stack)")
        slot, ret, _ = fr[0]
        return self._run_to_address(ret, lambda: self.reg("sp") == slot - 1, "finish")

    def until(self, where: str | None = None) -> Stop:
        if where is None:
            return self.next()
        return self._run_to_address(self.address(where), lambda: True, "step")

    def _run_to_address(self, address: int, ok, reason: str) -> Stop:
        added = address not in self.cpu.breakpoints
        if added:
            self.cpu.breakpoints.add(address)
        try:
            stop = self._go(extra=lambda pc: pc == address and ok())
        finally:
            if added:
                self.cpu.breakpoints.discard(address)
        if stop.reason == "finish":
            stop.reason = reason
        return stop

    def run_to(self, seconds: float | None = None, tick: int | None = None,
               cycle: int | None = None) -> Stop:
        """Run to an emulated time, the CPU's cycle, or the start of tick N (its N+1-th timer-0
        interrupt: the first instruction of the TINT0 routine; tick 0 is the first)."""
        if seconds is not None:
            cycle = self.sched.cycles(seconds) if self.board is not None else int(
                seconds * self.sched.clock_hz)
        if cycle is not None:
            stop = self._go(end_cycle=cycle)
            return stop
        if tick is not None:
            if self._vec is None:
                raise DebugError("run-to tick: the image has no TINT0 vector")
            if self.ticks > tick:
                raise DebugError(f"run-to tick {tick}: tick {self.ticks - 1} has begun already")
            stop = self._go(extra=lambda pc: pc == self._vec and self.ticks > tick)
            if stop.reason == "finish":
                stop.reason = "tick"
            return stop
        raise DebugError("run-to: a time (s), a cycle or a tick")

    # -- looking ----------------------------------------------------------------------------------
    def disassemble(self, address: int, count: int = 10) -> list[str]:
        from emulator.disasm import disassemble
        names = {a: n for a, n in self._by_address.items()}
        out = []
        for k in range(count):
            a = (address + k) & 0xFFFFFF
            w = self.bus.peek(a)
            lab = names.get(a)
            mark = "=>" if a == self.cpu.pc else "  "
            out.append(f"{mark} 0x{a:06X} {w:08X}  " + (f"<{lab}> " if lab else "") +
                       disassemble(w, a, names))
        return out

    def frames(self) -> list[tuple[int, int, str | None]]:
        """The stack's frames, innermost first: (slot, return address, interrupt names or None
        for a CALL's).  From SP down to the stack's base, each word that is an interrupt
        entry's return address (the entries the session saw, still on the stack) or the
        address after a CALL.  A frame-pointer-less stack is read this way by gdb too when it
        has no unwind table."""
        from emulator.bus import RAM1_START
        sp = self.reg("sp")
        irq = {slot: (ret, names) for slot, ret, names in self._irq_frames
               if slot <= sp and self.bus.peek(slot) & 0xFFFFFF == ret}
        out = []
        for a in range(sp, RAM1_START - 1, -1):
            w = self.bus.peek(a) & 0xFFFFFF
            if a in irq:
                out.append((a, w, irq[a][1]))
                continue
            if w == 0:
                continue
            prev = self._decoded((w - 1) & 0xFFFFFF)
            if prev.form is not None and prev.form.name in CALLS:
                out.append((a, w, None))
        return out

    def backtrace(self) -> list[str]:
        """The routines the CPU is in, innermost first (frames())."""
        out = [f"#0  0x{self.cpu.pc:06X} in {self.label_of(self.cpu.pc) or '??'}"]
        for k, (slot, w, names) in enumerate(self.frames(), 1):
            how = f"interrupted by {names}; " if names else ""
            out.append(f"#{k}  0x{w:06X} in {self.label_of(w) or '??'} ({how}return address "
                       f"at 0x{slot:06X})")
        return out

    def devices(self) -> dict:
        """Each device's state: the compiled devices' own words, or the Python devices'
        attributes; the CPU's pending interrupts and timers too."""
        out = {}
        if self.board is not None:
            for name, d in self.board.devices.items():
                st = d.state() if hasattr(d, "state") and callable(d.state) else None
                if st is None:
                    st = {k: v for k, v in vars(d).items() if not k.startswith("_") and
                          isinstance(v, (int, float, bool, str))}
                out[name] = st
        onchip = {}
        for nm, a in CHIP_REGISTERS.items():
            onchip[nm] = self.bus.peek(a)
        out["chip"] = onchip
        ie, if_ = self.reg("ie"), self.reg("if")
        out["interrupts"] = {"IE": _bit_names(ie), "IF (pending)": _bit_names(if_),
                             "GIE": bool(self.reg("st") & ST_GIE)}
        return out

    def cycles(self) -> dict:
        out = {"cycles": self.cpu.cycles, "instructions": self.cpu.instructions,
               "since_stop_cycles": self._run_cycles,
               "since_stop_instructions": self._run_instructions,
               "seconds": self.cpu.cycles / self.sched.clock_hz, "ticks": self.ticks,
               "in_tick_cycles": None if self.tick_cycle is None else
               self.cpu.cycles - self.tick_cycle}
        return out

    def state_hash(self) -> str:
        """sha256 of the machine's state: the CPU's registers, PC and cycles, every memory word
        the image uses, and on the compiled core the whole machine's bytes (memory, timing
        model, timers, event queue, every device, line and host end: Machine.save_state
        without its logs).  The state a test compares after going back and forth."""
        h = hashlib.sha256()
        for n in REG_NAMES:
            h.update(self.reg(n).to_bytes(8, "little", signed=False))
        h.update(self.cpu.pc.to_bytes(4, "little"))
        h.update(self.cpu.cycles.to_bytes(8, "little"))
        for s in self.image.sections:
            for a in range(s.address, s.address + len(s.words)):
                h.update(self.bus.peek(a).to_bytes(4, "little"))
        m = getattr(self.cpu, "m", None)
        if m is not None:
            h.update(m.save_state(False, True))
        return h.hexdigest()


def _bit_names(v: int) -> str:
    names = [INTERRUPT_NAMES.get(b, f"bit{b}") for b in range(16) if v >> b & 1]
    return " ".join(names) or "-"


def format_registers(s: Session) -> list[str]:
    r = s.registers()
    lines = []
    for i in range(8):
        v = r[f"r{i}"]
        lines.append(f"R{i}  0x{(v >> 32) & 0xFF:02X}{v & 0xFFFFFFFF:08X}  {fpu.ext_to_double(v):<15.9g}"
                     f"  AR{i} 0x{r[f'ar{i}'] & 0xFFFFFFFF:08X}")
    for names in (("dp", "ir0", "ir1", "bk"), ("sp", "iof", "rs", "re"), ("rc",)):
        lines.append("  ".join(f"{n.upper():>3} 0x{r[n] & 0xFFFFFFFF:08X}" for n in names))
    st = r["st"]
    flags = " ".join(n for n, b in ST_FLAGS if st & b) or "-"
    lines.append(f" ST 0x{st & 0xFFFFFFFF:08X}  [{flags}]")
    lines.append(f" IE 0x{r['ie'] & 0xFFFFFFFF:08X}  [{_bit_names(r['ie'])}]")
    lines.append(f" IF 0x{r['if'] & 0xFFFFFFFF:08X}  [{_bit_names(r['if'])}]")
    lines.append(f" PC 0x{r['pc']:06X}  {s.label_of(r['pc']) or ''}")
    return lines


# ------------------------------------------------------------------------------------------------
# the command line
# ------------------------------------------------------------------------------------------------
HELP = """commands (gdb's words):
  break ADDR|LABEL [if EXPR]   tbreak ...   delete [N]   info breakpoints
  watch|rwatch|awatch ADDR|LABEL|DEVICE.REGISTER   (e.g. watch adc.data, watch uart1.status)
  step|stepi [N]   next   finish   until [ADDR]   continue   run-to SECONDS | run-to tick N
  reverse-stepi [N]   reverse-continue   goto SECONDS | goto cycle N   (back: from a snapshot)
  checkpoint   restart N   delete checkpoint N   info checkpoints   info snapshots
  info registers   info devices   info symbol ADDR   x/Nw ADDR   x/Nf ADDR   x/Ni ADDR
  disassemble [ADDR [N]]   backtrace   print EXPR   set REG|[ADDR]|LABEL = VALUE
  display EXPR   undisplay   cycles   hash   help   quit
expressions: numbers, registers, labels (addresses), [ADDR] (memory word), f(X) (C3x float:
  of R0-R7 the 40-bit format, of anything else the 32-bit word),
  + - * / % & | ^ << >> ~ == != < <= > >= and or not"""


class Cli:
    """The command interpreter over a Session: `run_line` returns False on quit."""

    def __init__(self, session: Session, out=None):
        self.s = session
        self.out = out or sys.stdout
        #: gdb's checkpoints: snapshots taken by hand, by number
        self.checkpoints: dict = {}
        self._next_checkpoint = 0

    def say(self, text: str) -> None:
        print(text, file=self.out)

    def report(self, stop: Stop) -> None:
        self.say(str(stop))
        for d in self.s.disassemble(stop.pc, 1):
            self.say(d)
        for k, e in enumerate(self.s.displays, 1):
            try:
                self.say(f"{k}: {e} = {_fmt(self.s.evaluate(e))}")
            except DebugError as err:
                self.say(f"{k}: {err}")

    def run_line(self, line: str) -> bool:
        line = line.strip()
        if not line or line.startswith("#"):
            return True
        try:
            return self._dispatch(line)
        except DebugError as e:
            self.say(f"error: {e}")
        except (ValueError, IndexError) as e:
            self.say(f"error: {line!r}: {e}")
        return True

    def _dispatch(self, line: str) -> bool:
        s = self.s
        word, _, rest = line.partition(" ")
        rest = rest.strip()
        if word.startswith("x/") or word == "x":
            return self._examine(word, rest)
        cmd = ALIASES.get(word, word)
        if cmd in ("quit", "exit"):
            return False
        if cmd == "help":
            self.say(HELP)
        elif cmd in ("break", "tbreak"):
            where, cond = rest, None
            if " if " in f" {rest} ":
                where, _, cond = rest.partition(" if ")
            if not where:
                raise DebugError(f"{cmd} ADDR|LABEL [if EXPR]")
            n = s.break_at(where, cond.strip() if cond else None, temporary=cmd == "tbreak")
            bp = s.breakpoints[n]
            self.say(f"breakpoint {n} at 0x{bp.address:06X}" +
                     (f" <{s.label_of(bp.address)}>" if s.label_of(bp.address) else "") +
                     (f" if {bp.condition}" if bp.condition else ""))
        elif cmd in ("watch", "rwatch", "awatch"):
            kind = {"watch": "write", "rwatch": "read", "awatch": "access"}[cmd]
            n = s.watch(rest, kind)
            self.say(f"watchpoint {n} ({kind}) at 0x{s.watchpoints[n].address:06X} {rest}")
        elif cmd == "delete" and rest.split()[:1] == ["checkpoint"]:
            n = _whole(rest.split()[1:], "delete checkpoint N")
            if self.checkpoints.pop(n, None) is None:
                raise DebugError(f"no checkpoint {n}")
        elif cmd == "delete":
            s.delete(int(rest) if rest else None)
        elif cmd == "checkpoint":
            self._next_checkpoint += 1
            self.checkpoints[self._next_checkpoint] = s.state()
            self.say(f"checkpoint {self._next_checkpoint}: cycle {s.cpu.cycles:,}, instruction "
                     f"{s.cpu.instructions:,}, PC 0x{s.cpu.pc:06X}")
        elif cmd == "restart":
            n = _whole(rest.split(), "restart N")
            if n not in self.checkpoints:
                raise DebugError(f"no checkpoint {n} (info checkpoints lists them)")
            s.restore(self.checkpoints[n])
            self.report(s._stop("restart", f"checkpoint {n}"))
        elif cmd in ("stepi", "step"):
            self.report(s.stepi(int(rest) if rest else 1))
        elif cmd == "next":
            self.report(s.next())
        elif cmd == "finish":
            self.report(s.finish())
        elif cmd == "until":
            self.report(s.until(rest or None))
        elif cmd == "continue":
            self.report(s.cont())
        elif cmd == "reverse-stepi":
            self.report(s.reverse_stepi(int(rest) if rest else 1))
        elif cmd == "reverse-continue":
            self.report(s.reverse_continue())
        elif cmd == "goto":
            parts = rest.split()
            if len(parts) == 2 and parts[0] == "cycle":
                self.report(s.goto(cycle=int(parts[1], 0)))
            elif len(parts) == 1:
                self.report(s.goto(seconds=float(parts[0])))
            else:
                raise DebugError("goto SECONDS | goto cycle N")
        elif cmd == "run-to":
            parts = rest.split()
            if len(parts) == 2 and parts[0] == "tick":
                self.report(s.run_to(tick=int(parts[1])))
            elif len(parts) == 1:
                self.report(s.run_to(seconds=float(parts[0])))
            else:
                raise DebugError("run-to SECONDS | run-to tick N")
        elif cmd == "info":
            self._info(rest)
        elif cmd == "disassemble":
            parts = rest.split()
            a = s.address(parts[0]) if parts else s.cpu.pc
            for ln in s.disassemble(a, int(parts[1]) if len(parts) > 1 else 10):
                self.say(ln)
        elif cmd == "backtrace":
            for ln in s.backtrace():
                self.say(ln)
        elif cmd == "print":
            self.say(_fmt(s.evaluate(rest)))
        elif cmd == "set":
            target, eq, value = rest.partition("=")
            if not eq:
                raise DebugError("set REG|[ADDR]|LABEL = VALUE")
            s.set(target.strip().removeprefix("var ").strip(), s.evaluate(value))
        elif cmd == "display":
            s.evaluate(rest)
            s.displays.append(rest)
            self.say(f"{len(s.displays)}: {rest} = {_fmt(s.evaluate(rest))}")
        elif cmd == "undisplay":
            s.displays.clear()
        elif cmd == "cycles":
            c = s.cycles()
            tick = "" if c["in_tick_cycles"] is None else \
                f"; tick {c['ticks'] - 1}: {c['in_tick_cycles']:,} cycles since its TINT0"
            self.say(f"cycles {c['cycles']:,} ({c['seconds']:.9f} s), instructions "
                     f"{c['instructions']:,}; the last command ran {c['since_stop_cycles']:,} "
                     f"cycles, {c['since_stop_instructions']:,} instructions" + tick)
        elif cmd == "hash":
            self.say(s.state_hash())
        else:
            raise DebugError(f"unknown command {word!r} (help lists them)")
        return True

    def _info(self, what: str) -> None:
        s = self.s
        w = what.split()
        if not w:
            raise DebugError("info registers|devices|breakpoints|symbol ADDR")
        if w[0] in ("registers", "reg", "r"):
            for ln in format_registers(s):
                self.say(ln)
        elif w[0] == "devices":
            for name, st in s.devices().items():
                self.say(f"{name}: " + ", ".join(f"{k}={_fmt(v)}" for k, v in st.items()))
        elif w[0] in ("breakpoints", "break", "watchpoints"):
            for bp in s.breakpoints.values():
                self.say(f"{bp.number} {'tbreak' if bp.temporary else 'break'} 0x{bp.address:06X}"
                         f" {s.label_of(bp.address) or ''} hits {bp.hits}" +
                         (f" if {bp.condition}" if bp.condition else ""))
            for wp in s.watchpoints.values():
                self.say(f"{wp.number} watch ({wp.kind}) 0x{wp.address:06X} {wp.label} "
                         f"hits {wp.hits}")
        elif w[0] == "checkpoints":
            for n, sn in sorted(self.checkpoints.items()):
                self.say(f"{n} cycle {sn.meta[1]:,} instruction {sn.meta[0]:,} "
                         f"({sn.nbytes:,} bytes)")
        elif w[0] == "snapshots":
            i = s.snapshot_info()
            self.say(f"{i['count']} snapshots, {i['bytes']:,} bytes of a budget of "
                     f"{i['budget']:,} ({i['dropped']} thinned out); the oldest at cycle "
                     f"{i['oldest_cycle']:,}, one every {s.snapshot_every:,} cycles while running")
        elif w[0] == "symbol" and len(w) > 1:
            a = s.address(w[1])
            self.say(f"0x{a:06X} is {s.label_of(a) or 'not near a symbol'}")
        else:
            raise DebugError(f"info {what}: registers, devices, breakpoints, checkpoints, "
                             f"snapshots or symbol ADDR")

    def _examine(self, word: str, rest: str) -> bool:
        s = self.s
        spec = word[2:] if word.startswith("x/") else "1w"
        digits = "".join(ch for ch in spec if ch.isdigit())
        fmt = spec[len(digits):] or "w"
        n = int(digits) if digits else 1
        if fmt not in ("w", "x", "f", "i", "d"):
            raise DebugError(f"x/N{fmt}: formats w (hex words), d, f (floats), i (instructions)")
        if not rest:
            raise DebugError("x/Nw ADDR")
        a = s.address(rest)
        if fmt == "i":
            for ln in s.disassemble(a, n):
                self.say(ln)
            return True
        words = s.mem(a, n)
        for k in range(0, n, 4):
            vals = words[k:k + 4]
            if fmt == "f":
                txt = "  ".join(f"{fpu.single_to_double(v):.9g}" for v in vals)
            elif fmt == "d":
                txt = "  ".join(str(v - (1 << 32) if v >> 31 else v) for v in vals)
            else:
                txt = "  ".join(f"0x{v:08X}" for v in vals)
            lab = s.label_of(a + k)
            self.say(f"0x{a + k:06X}" + (f" <{lab}>" if lab else "") + f":  {txt}")
        return True


ALIASES = {"b": "break", "c": "continue", "cont": "continue", "s": "step", "si": "stepi",
           "n": "next", "ni": "next", "fin": "finish", "u": "until", "bt": "backtrace",
           "where": "backtrace", "p": "print", "d": "delete", "disas": "disassemble",
           "i": "info", "q": "quit", "tb": "tbreak", "disp": "display", "rsi": "reverse-stepi",
           "reverse-step": "reverse-stepi", "rc": "reverse-continue"}


def _whole(words: list[str], usage: str) -> int:
    if len(words) != 1 or not words[0].isdigit():
        raise DebugError(usage)
    return int(words[0])


def _fmt(v) -> str:
    if isinstance(v, bool):
        return str(int(v))
    if isinstance(v, int):
        return f"{v} (0x{v & 0xFFFFFFFFFF:X})" if v >= 0 else f"{v}"
    if isinstance(v, float):
        return f"{v:.9g}"
    return str(v)


def _parser():
    from .board_run import _Parser
    from emulator.core import add_option
    p = _Parser(prog="python -m emulator debug",
                description="Debug firmware on the board (or a bare program).")
    p.add_argument("--board", metavar="FILE")
    src = p.add_mutually_exclusive_group()
    src.add_argument("--image", metavar="FILE")
    src.add_argument("--firmware", metavar="SRC.asm")
    src.add_argument("--bare", metavar="IMAGE", help="a program on the bare machine (no board)")
    p.add_argument("--trace", metavar="FILE")
    p.add_argument("--compass", choices=("on", "off"))
    p.add_argument("--estimator", choices=tuple(ESTIMATORS), default=None,
                   help="the firmware's roll/pitch estimator (as run --estimator)")
    p.add_argument("--define", metavar="NAME=VALUE", action="append", default=[])
    p.add_argument("--snapshot-memory", metavar="MB", default=str(SNAPSHOT_BUDGET_MB),
                   help=f"the snapshots' memory budget for going back (default "
                        f"{SNAPSHOT_BUDGET_MB} MB)")
    p.add_argument("-x", dest="script", metavar="FILE", help="commands to run first")
    p.add_argument("--batch", action="store_true", help="exit after -x FILE (no prompt)")
    add_option(p)
    return p


def main(argv: list[str]) -> int:
    from .board_run import parse_command_line
    args = parse_command_line(_parser(), argv, "debug")
    if args is None:
        return 2
    try:
        snapshot_mb = float(args.snapshot_memory)
    except ValueError:
        snapshot_mb = float("nan")
    if not snapshot_mb > 0 or snapshot_mb == float("inf"):
        print(f"error: --snapshot-memory: {args.snapshot_memory!r} is not a positive number of "
              f"MB", file=sys.stderr)
        return 2
    script = []
    if args.script:
        try:
            with open(args.script, encoding="utf-8") as f:
                script = f.read(1 << 20).splitlines()
        except (OSError, UnicodeDecodeError) as e:
            print(f"error: -x {args.script}: cannot read: {getattr(e, 'strerror', e)}",
                  file=sys.stderr)
            return 2
    try:
        from emulator.core import CoreError, choose
        from emulator.image import ImageError
        core = choose(args.core)
        s = Session(board=args.board, image=args.image, firmware=args.firmware,
                    trace=args.trace, bare=args.bare,
                    compass=None if args.compass is None else args.compass == "on",
                    core=core, defines=args.define, snapshot_mb=snapshot_mb,
                    estimator=args.estimator)
    except (DebugError, ImageError, OSError, CoreError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from emulator.core import announce
    announce()
    cli = Cli(s)
    for line in script:
        if not cli.run_line(line):
            return 0
    if args.batch:
        return 0
    try:
        import readline  # noqa: F401  line editing and history on a terminal
    except ImportError:
        pass
    while True:
        try:
            line = input("(c31) ")
        except EOFError:
            print()
            return 0
        except KeyboardInterrupt:
            print()
            continue
        if not cli.run_line(line):
            return 0
