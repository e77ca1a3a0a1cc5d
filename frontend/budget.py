"""The 10 ms budget report: what each timer-0 tick of the firmware cost, and where the cycles went.

    meter = BudgetMeter(board.cpu, image)     # observes the CPU (cpu.observe)
    result = board.run(seconds)
    report = meter.report(result, board.spec) # the dict written as budget.json
    budget_line(report)                       # "worst 12,345 of 166,667 cycles (7.4 %), median ..."

Definitions (the documentation has nothing to say about a report, so each is our choice):
- A tick starts when the CPU takes the timer-0 interrupt (TINT0, IF bit 8): the cycle its
  interrupt entry (the timing model's cost, else emulator.cpu.INTERRUPT_ENTRY_CYCLES) began, i.e. the timer's period match when
  the CPU was idle, else the end of the instruction it was executing.  It ends with the first IDLE the CPU executes after that (the firmware's
  "done, sleep until the next tick").  Its cycles are all H1 cycles in between, so interrupt entry
  and any other interrupt routine that runs inside the tick count.  A TINT0 taken while a tick is
  still open (the tick overran its 10 ms) does not start a new tick: it is counted in
  `missed_ticks`, and the open tick goes on to its IDLE (so an overrun shows as > budget).  A tick
  still open at the end of the run counts (up to the end) when it is already over budget.
- `budget_cycles`: H1 cycles in 10 ms (TICK_SECONDS) rounded to the nearest cycle.
- `median_cycles`: the middle value (the mean of the two middle values for an even count);
  `p99_cycles`: nearest rank, the smallest tick that at least 99 % of the ticks do not exceed.
- `headroom`: 1 - max_cycles / budget_cycles.
- Per-routine cycles (ROUTINES_INCLUSIVE = False): exclusive of calls, i.e. the cycles of the
  instructions whose address lies from a label of a loaded section to the next label; a call's
  callee is charged to the callee.  Interrupt entry cycles (not an instruction) are listed as
  "(interrupt entry)"; addresses before the first label as "(no label)".
- Routine totals: the same cycles by routine (a label entered by a CALL or a vector) with the
  labels inside it, e.g. the compass parser `pbyte` with its `pb_*` branches.
- Interrupt latency: TINT0 only (the one source whose request time the CPU side knows): H1
  cycles from the timer's period match to the first instruction of the interrupt routine.
- Cycles by cause: the CPU's timing model totals (`cpu.timing.totals`, emulator/timing.py
  CAUSES) when the CPU has one; without it every cycle is the instruction table's, all "base"
  (`cycles_by_cause_source` says which).
- UART line utilisation: bit cells of the characters the host end received (start + data + parity
  + stop, peripherals/serialline.LineSettings.cells) over the bit cells in the run, per UART.

Speed: nothing observes the CPU.  It keeps its own record when asked (CPU.enable_budget_log):
each interrupt taken (its cycles before and after the entry, and TINT0's last period match), each
IDLE run (the cycle it ended), and the cycles of each PC; the meter folds that into ticks after
each run step.  The compiled core keeps the same record in C.
"""
from __future__ import annotations

import bisect
import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from emulator import cpu as _cpu
from emulator.cpu import TINT0
from emulator.isa import FORMS, FORMS_BY_TOP9


def _firmware_constants():
    from firmware.constants import read_constants
    return read_constants()


#: seconds of one firmware tick: the firmware's TICK_HZ (firmware/constants.asm; the paper samples
#: the sensors at 100 Hz), the one place that number lives
TICK_SECONDS = 1.0 / _firmware_constants()["TICK_HZ"]
#: per-routine cycles count the routine's own instructions only (not its callees')
ROUTINES_INCLUSIVE = False
#: the IDLE instruction word (SPRU031 13 IDLE: 0x06000000), from the instruction table
IDLE_WORD = next(f.bits for f in FORMS if f.name == "idle")
#: cause names when the CPU has no timing model (emulator/timing.py CAUSES order)
CAUSES = ("base", "branch", "register", "memory", "wait")


def budget_cycles(clock_hz: float, seconds: float = TICK_SECONDS) -> int:
    """H1 cycles in one tick, to the nearest cycle (16 666 666.5 Hz x 10 ms = 166 666.665
    -> 166 667)."""
    return int(math.floor(clock_hz * seconds + 0.5))


def median(values) -> float:
    """The middle value; the mean of the two middle ones for an even count (0 when empty): an
    int when that mean is whole."""
    return median_sorted(sorted(values))


def median_sorted(v) -> float:
    n = len(v)
    if n == 0:
        return 0
    if n % 2:
        return int(v[n // 2])
    a, b = int(v[n // 2 - 1]), int(v[n // 2])
    return (a + b) // 2 if (a + b) % 2 == 0 else (a + b) / 2


def percentile(values, p: float) -> int:
    """Nearest rank: the smallest value with at least p % of the values <= it (0 when empty)."""
    return percentile_sorted(sorted(values), p)


def percentile_sorted(v, p: float) -> int:
    if not len(v):
        return 0
    k = max(1, math.ceil(p / 100 * len(v)))
    return int(v[k - 1])


@dataclass
class Tick:
    start: int          # cycle the tick began (see the module docstring)
    end: int            # cycle its IDLE finished
    missed: int = 0     # TINT0s taken while it was open

    @property
    def cycles(self) -> int:
        return self.end - self.start


class TickTable(Sequence):
    """Ticks as columns (`starts`, `ends`, `missed`, `cycles`: int64 arrays), so a run of hours
    costs arrays, not objects; indexing and iteration give Tick, and it equals a list of Tick
    with the same ticks."""

    def __init__(self, starts=(), ends=(), missed=()):
        self.starts = np.asarray(starts, dtype=np.int64)
        self.ends = np.asarray(ends, dtype=np.int64)
        self.missed = np.asarray(missed, dtype=np.int64)

    @property
    def cycles(self) -> np.ndarray:
        return self.ends - self.starts

    def column(self, name: str) -> np.ndarray:
        """One Tick attribute of every tick: start, end, missed or cycles."""
        return {"start": self.starts, "end": self.ends, "missed": self.missed}.get(name) \
            if name != "cycles" else self.cycles

    def __len__(self) -> int:
        return len(self.starts)

    def __getitem__(self, k):
        if isinstance(k, slice):
            return TickTable(self.starts[k], self.ends[k], self.missed[k])
        return Tick(int(self.starts[k]), int(self.ends[k]), int(self.missed[k]))

    def __iter__(self):
        for s, e, m in zip(self.starts.tolist(), self.ends.tolist(), self.missed.tolist()):
            yield Tick(s, e, m)

    def __eq__(self, other) -> bool:
        if isinstance(other, (list, tuple, TickTable)):
            return list(self) == list(other)
        return NotImplemented


_NO_LOG = np.zeros((0, 6), dtype=np.int64)
#: opcode bits 31-23 of the CALL forms (routine_totals decodes only the words that have them)
_CALL_TOP9 = frozenset(top for top, forms in FORMS_BY_TOP9.items()
                       if any(f.name.startswith("call") for f in forms))


class BudgetMeter:
    """Records ticks, per-address cycles and TINT0 latencies from the CPU's own record
    (CPU.enable_budget_log: the interrupts it took and the IDLEs it ran, and cycles per PC),
    which keeps the CPU's fast loops on.  Reading `ticks`, `latencies`, `pc_cycles`,
    `entry_cycles` or `missed_ticks` first folds in what the CPU recorded since (`update()`;
    the board runner calls it now and then during a long run to keep the CPU's record short).
    The record is folded with numpy, a block of entries at a time."""

    def __init__(self, cpu, image=None):
        self.cpu = cpu
        self.image = image
        self._blocks: list[tuple] = []          # (starts, ends, missed) of the closed ticks
        self._lat_blocks: list[np.ndarray] = []
        self._pc_cycles: dict[int, int] = {}
        self._entry_cycles = 0
        self._missed = 0
        self._open: tuple[int, int] | None = None   # (start, missed) of the tick still open
        self._exec_total = 0
        #: called with each block of the CPU's record as it is folded (frontend/vcd.py)
        self.on_log = None
        self.cpu.enable_budget_log()

    def update(self, profile: bool = True) -> None:
        """Fold the CPU's record into ticks (see the module docstring for the definitions), and
        its cycles per PC unless profile=False (they are bounded by the code's size: a caller
        updating often may leave them for the end)."""
        log = self.cpu.take_log_array()
        if len(log):
            self._fold(log)
            if self.on_log is not None:
                self.on_log(log)
        prof = self.cpu.take_profile() if profile else None
        if prof:
            pcs = self._pc_cycles
            for pc, c in prof.items():
                pcs[pc] = pcs.get(pc, 0) + c
                self._exec_total += c

    def _fold(self, log: np.ndarray) -> None:
        """One block of the record, rows (kind, bit, before, after, entry, match) in order.  A
        tick opens at a TINT0 taken with none open and closes at the next IDLE; the TINT0s taken
        while it is open are its misses; an IDLE with no tick open closes nothing."""
        kind, bit, before, after, entry, match = log.T
        ints = kind == _cpu.LOG_INTERRUPT
        self._entry_cycles += int(entry[ints].sum())
        tint = ints & (bit == TINT0)
        hit = tint & (match >= 0)
        if hit.any():
            self._lat_blocks.append(after[hit] - match[hit])
        ev = np.flatnonzero(tint | (kind == _cpu.LOG_IDLE))
        if not len(ev):
            return
        is_t = tint[ev]
        is_i = ~is_t
        # group g: the events after the g-th IDLE up to and including the (g + 1)-th
        g = np.cumsum(is_i) - is_i
        ngroups = int(g[-1]) + 1
        n_t = np.bincount(g[is_t], minlength=ngroups)
        first_t = np.full(ngroups, -1, dtype=np.int64)
        gt = g[is_t]
        if len(gt):
            u, k = np.unique(gt, return_index=True)
            first_t[u] = ev[is_t][k]
        closer = np.full(ngroups, -1, dtype=np.int64)
        closer[g[is_i]] = ev[is_i]
        start = np.where(first_t >= 0, before[np.maximum(first_t, 0)], 0)
        missed = np.maximum(n_t - 1, 0)
        opened = n_t > 0
        if self._open is not None:              # the tick open before this block: group 0's
            start[0] = self._open[0]
            missed[0] = self._open[1] + n_t[0]
            opened[0] = True
        self._missed += int(missed.sum()) - (self._open[1] if self._open is not None else 0)
        closed = opened & (closer >= 0)
        if closed.any():
            self._blocks.append((start[closed], after[closer[closed]], missed[closed]))
        last = ngroups - 1
        self._open = (int(start[last]), int(missed[last])) \
            if opened[last] and closer[last] < 0 else None

    def _fresh(self, value):
        self.update()
        return value() if callable(value) else value

    def _table(self) -> TickTable:
        if not self._blocks:
            return TickTable()
        if len(self._blocks) > 1:
            self._blocks = [tuple(np.concatenate(c) for c in zip(*self._blocks))]
        return TickTable(*self._blocks[0])

    def _latency_array(self) -> np.ndarray:
        if len(self._lat_blocks) > 1:
            self._lat_blocks = [np.concatenate(self._lat_blocks)]
        return self._lat_blocks[0] if self._lat_blocks else np.zeros(0, dtype=np.int64)

    ticks = property(lambda self: self._fresh(self._table))
    latencies = property(lambda self: self._fresh(lambda: self._latency_array().tolist()))
    pc_cycles = property(lambda self: self._fresh(self._pc_cycles))
    entry_cycles = property(lambda self: self._fresh(self._entry_cycles))
    missed_ticks = property(lambda self: self._fresh(self._missed))

    # ---------------------------------------------------------------------------------------
    def routines(self) -> dict[str, int]:
        """Cycles per routine (label to next label, exclusive of calls), largest first."""
        labels = []
        if self.image is not None:
            code = [(s.address, s.address + len(s.words)) for s in self.image.sections
                    if not s.bss and s.words]
            for sym in self.image.symbols.values():
                if sym.section is None:
                    continue
                if any(lo <= sym.value < hi for lo, hi in code):
                    labels.append((sym.value, sym.name))
        labels.sort()
        addrs = [a for a, _ in labels]
        out: dict[str, int] = {}
        for pc, cyc in self.pc_cycles.items():
            i = bisect.bisect_right(addrs, pc) - 1
            name = labels[i][1] if i >= 0 else "(no label)"
            out[name] = out.get(name, 0) + cyc
        if self.entry_cycles:
            out["(interrupt entry)"] = self.entry_cycles
        return dict(sorted(out.items(), key=lambda kv: (-kv[1], kv[0])))

    def routine_totals(self) -> dict[str, int]:
        """Cycles per routine with its local labels: the labels that are entered by a CALL
        (decoded from the image), an interrupt or reset vector (the words of a section named
        "vectors") start a routine; every other label's cycles go to the routine before it.
        Largest first."""
        from emulator.decode import decode
        per_label = self.routines()
        if self.image is None:
            return per_label
        entries = set()
        for s in self.image.sections:
            if s.bss or not s.words:
                continue
            if s.name == "vectors":
                entries.update(w & 0xFFFFFF for w in s.words)
                continue
            for k, w in enumerate(s.words):
                if w >> 23 not in _CALL_TOP9:       # no CALL form has these opcode bits
                    continue
                d = decode(w, s.address + k)
                if d.form is not None and d.form.name.startswith("call") and d.ops and \
                        hasattr(d.ops[0], "address"):
                    entries.add(d.ops[0].address)
        where = {sym.name: sym.value for sym in self.image.symbols.values()
                 if sym.section is not None}
        starts = sorted((a, n) for n, a in where.items() if a in entries)
        addrs = [a for a, _ in starts]
        out: dict[str, int] = {}
        for name, cyc in per_label.items():
            a = where.get(name)
            i = bisect.bisect_right(addrs, a) - 1 if a is not None else -1
            key = starts[i][1] if i >= 0 else name
            out[key] = out.get(key, 0) + cyc
        return dict(sorted(out.items(), key=lambda kv: (-kv[1], kv[0])))

    def report(self, result, spec, seconds: float | None = None) -> dict:
        """The budget.json dict for a finished run (result: peripherals.board.RunResult)."""
        self.update()
        clock = spec.clock_hz
        budget = budget_cycles(clock)
        table = self._table()
        starts, cyc = table.starts, table.cycles
        if self._open is not None and result.cycles - self._open[0] > budget:
            # still running at the end and already over budget: it counts (unfinished)
            starts = np.append(starts, self._open[0])
            cyc = np.append(cyc, result.cycles - self._open[0])
        worst = None
        if len(cyc):
            top = np.flatnonzero(cyc == cyc.max())          # the earliest of the longest
            worst = int(starts[top[np.argmin(starts[top])]])
        srt = np.sort(cyc)
        seconds = result.seconds if seconds is None else seconds
        timing = getattr(self.cpu, "timing", None)
        totals = getattr(timing, "totals", None)
        if isinstance(totals, dict):
            causes = {k: int(v) for k, v in totals.items()}
            cause_source = "timing model (cpu.timing.totals)"
        else:
            causes = dict.fromkeys(CAUSES, 0)
            causes["base"] = self._exec_total + self.entry_cycles
            cause_source = "instruction table only (the CPU has no timing model)"
        lat = np.sort(self._latency_array())
        report = {
            "clock_hz": clock,
            "clkin_hz": spec.clkin_hz,
            "tick_seconds": TICK_SECONDS,
            "budget_cycles": budget,
            "ticks": len(cyc),
            "missed_ticks": self._missed,
            "min_cycles": int(srt[0]) if len(srt) else 0,
            "median_cycles": median_sorted(srt),
            "p99_cycles": percentile_sorted(srt, 99),
            "max_cycles": int(srt[-1]) if len(srt) else 0,
            "worst_tick_t": round(worst / clock, 9) if worst is not None else None,
            "headroom": round(1 - (int(srt[-1]) if len(srt) else 0) / budget, 6),
            "busy_cycles": self._exec_total + self.entry_cycles,
            "run_cycles": result.cycles,
            "routines_inclusive_of_calls": ROUTINES_INCLUSIVE,
            "routine_totals": self.routine_totals(),
            "routines": self.routines(),
            "cycles_by_cause": causes,
            "cycles_by_cause_source": cause_source,
            "interrupt_latency": {
                "interrupt": "TINT0",
                "definition": "H1 cycles from the timer-0 period match to the first instruction "
                              "of its interrupt routine",
                "count": len(lat),
                "min_cycles": int(lat[0]) if len(lat) else None,
                "median_cycles": median_sorted(lat) if len(lat) else None,
                "max_cycles": int(lat[-1]) if len(lat) else None,
                "max_us": round(int(lat[-1]) / clock * 1e6, 3) if len(lat) else None,
            },
            "uarts": uart_utilisation(result, spec, seconds),
            "violations": [{"t": round(v.time_s, 9), "cycle": v.cycle, "pc": f"0x{v.pc:06X}",
                            "device": v.device, "what": v.what} for v in result.violations],
        }
        return report


def uart_utilisation(result, spec, seconds: float) -> dict:
    """Per UART: bytes the host end received and the fraction of the line's time they took."""
    out = {}
    for name, bs in result.serial.items():
        host = spec.devices[name].config.host
        cells = float(host.cells)
        util = len(bs) * cells / host.baud / seconds if seconds > 0 else 0.0
        out[name] = {"baud": host.baud, "bytes": len(bs), "bits_per_char": cells,
                     "utilisation": round(util, 6)}
    return out


def budget_line(report: dict) -> str:
    """`worst 12,345 of 166,667 cycles (7.4 %), median 10,000 (6.0 %), p99 ..., at t = ... s`."""
    b = report["budget_cycles"]
    if not report["ticks"]:
        return f"no complete tick (TINT0 to IDLE) in the run; budget {b:,} cycles"

    def pc(v):
        return f"{100 * v / b:.1f} %"
    med = report["median_cycles"]
    med_s = f"{med:,}" if isinstance(med, int) else f"{med:,.1f}"
    line = (f"worst {report['max_cycles']:,} of {b:,} cycles ({pc(report['max_cycles'])}), "
            f"median {med_s} ({pc(med)}), p99 {report['p99_cycles']:,} "
            f"({pc(report['p99_cycles'])}), over {report['ticks']:,} ticks; worst tick at "
            f"t = {report['worst_tick_t']:.3f} s")
    if report["missed_ticks"]:
        line += f"; {report['missed_ticks']} ticks missed (overran)"
    return line
