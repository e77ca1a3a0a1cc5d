"""Waveforms of the board's signals as a Value Change Dump (IEEE Std 1364-2005, clause 18), the
file GTKWave and other viewers open:

    python -m emulator run --seconds 0.05 --vcd out/board.vcd [--signals 'uart1.*,adc.*']

Signals (names in the file; `--signals` takes names or shell patterns, comma-separated):
  cpu.idle          1 from the end of an IDLE instruction to the next interrupt entry (the
                    budget log's IDLE and interrupt rows)
  cpu.tint0         timer 0's TSTAT: high for one H1 cycle at each period match (pulse mode,
                    UG 12-6) that the CPU took
  cpu.int0..int3    the interrupt pins (active low: 0 = asserted), from the board lines wired to
                    them in the board file's [interrupts]
  cpu.xf0, xf1      the XF pins when IOF makes them outputs (z: an input)
  UART.txd, .rxd    the 8251's serial data lines (1 = mark)
  UART.txrdy, .rxrdy, .txempty, .syndet   its status pins (the board lines)
  MUX.addr, .en     the ADG506's address (4 bits) and enable, as the firmware last wrote them
  ADC.busy          the AD1671 converting: from the start write to the end of its conversion
  ADC.dav           its data-valid line
  LED.value         the LED latch
  cs.REGION         a chip select of the I/O space (active low) for each device register region
                    of the board file (e.g. cs.uart1.data): low for 1 + the region's wait states
                    H1 cycles from the access (our choice: the access's bus cycle with its
                    wait states; the board's decoder is not in the paper)
Times are the devices' exact time base (peripherals/timebase.py) rounded to the nearest
nanosecond (`$timescale 1 ns`).  Both cores record them as they change: the compiled devices
in C (emulator/_ccore/devices.c, `board_probe`), the Python devices through the board's line
changes, taps on the I/O regions and the serial lines' history; the two files are the same
bytes (tested).  The file is written as the run goes, in time order, so a long run costs the
file, not memory.  No date goes into the file: the same run gives the same bytes.
"""
from __future__ import annotations

import bisect
import fnmatch
from pathlib import Path

import numpy as np

from peripherals.cboard import PK_ADC, PK_CS, PK_IOF, PK_LINE, PK_MUX

#: VCD time units per second: nanoseconds (written as the file's $timescale)
UNITS_PER_S = 10 ** 9
_TIMESCALE = {10 ** 9: "1 ns", 10 ** 12: "1 ps", 10 ** 6: "1 us"}
#: timer 0's TSTAT pulse, H1 cycles (pulse mode: one H1 cycle per period, UG 12-6)
TINT0_PULSE_CYCLES = 1
# the compiled devices' record (emulator/_ccore/devices.c): rows of (tick, PK_* kind << 16 |
# index, value), the kinds' codes written once in peripherals/cboard.py
_PROBE = np.dtype([("tick", "<i8"), ("sig", "<i4"), ("value", "<i4")])


class VcdError(Exception):
    """A bad --signals list or a board/core that cannot record (the message is the line)."""


def _ident(k: int) -> str:
    """The k-th identifier code: printable ASCII 33-126, base 94 (clause 18.2.1)."""
    out = ""
    k += 1
    while k:
        k -= 1
        out = chr(33 + k % 94) + out
        k //= 94
    return out


class VcdWriter:
    """The format: declarations of 1-bit wires and n-bit vectors in nested scopes, then value
    changes in time order (a change to the value already held is not written)."""

    def __init__(self, fh, comment: str = ""):
        self.fh = fh
        self.comment = comment
        self.vars: list[tuple[str, int]] = []       # (dotted name, width)
        self._last: list = []
        self._time = None
        self._started = False

    def add(self, name: str, width: int = 1) -> int:
        self.vars.append((name, width))
        self._last.append(None)
        return len(self.vars) - 1

    def _fmt(self, k: int, value) -> str:
        width = self.vars[k][1]
        if width == 1:
            return f"{value}{_ident(k)}"
        if isinstance(value, str):
            return f"b{value} {_ident(k)}"
        return f"b{int(value):b} {_ident(k)}"

    def header(self, initial: dict[int, object]) -> None:
        w = self.fh.write
        w("$version c31-imu emulator (python -m emulator run --vcd) $end\n")
        if self.comment:
            w(f"$comment {self.comment} $end\n")
        w(f"$timescale {_TIMESCALE[UNITS_PER_S]} $end\n")
        tree: dict = {}
        for k, (name, width) in enumerate(self.vars):
            *scopes, leaf = name.split(".")
            node = tree
            for sc in ["board", *scopes]:
                node = node.setdefault(sc, {})
            node[leaf] = (k, width)

        def emit(node, depth):
            for key, v in node.items():
                if isinstance(v, dict):
                    w(f"$scope module {key} $end\n")
                    emit(v, depth + 1)
                    w("$upscope $end\n")
                else:
                    k, width = v
                    kind = "wire"
                    rng = f" [{width - 1}:0]" if width > 1 else ""
                    w(f"$var {kind} {width} {_ident(k)} {key}{rng} $end\n")
        emit(tree, 0)
        w("$enddefinitions $end\n#0\n$dumpvars\n")
        for k in range(len(self.vars)):
            v = initial.get(k, "x")
            self._last[k] = v
            w(self._fmt(k, v) + "\n")
        w("$end\n")
        self._time = 0
        self._started = True

    def changes(self, times, sigs, values) -> None:
        """Value changes (ns, variable index, value), already in time order."""
        w = self.fh.write
        last = self._last
        out = []
        for t, k, v in zip(times, sigs, values):
            if last[k] == v:
                continue
            last[k] = v
            if t != self._time:
                if t < self._time:
                    raise ValueError(f"VCD time going back: {t} < {self._time}")
                out.append(f"#{t}")
                self._time = t
            out.append(self._fmt(k, v))
        if out:
            w("\n".join(out) + "\n")


class _Tap:
    """A Python device behind an I/O region, seen by the waveform recorder (chip selects, the
    multiplexer's settings, the converter's start)."""

    def __init__(self, dev, region: str, src):
        self._dev, self._region, self._src = dev, region, src

    def __getattr__(self, name):
        return getattr(self._dev, name)

    def read(self, a):
        self._src.access(self._region, self._dev)
        return self._dev.read(a)

    def write(self, a, v):
        src, dev = self._src, self._dev
        src.access(self._region, dev)
        kind = getattr(dev, "KIND", "")
        if kind == "adg506":
            before = (dev.input_no, dev.enabled)
            dev.write(a, v)
            if (dev.input_no, dev.enabled) != before:
                src.mux(dev)
        elif kind == "ad1671":
            busy = dev.busy
            dev.write(a, v)
            if dev.busy and not busy:
                src.event(f"{dev.name}.busy", "1")
        else:
            dev.write(a, v)


class _PythonSource:
    """The Python core's board: what its devices did, as the compiled devices record it."""

    def __init__(self, probe, board):
        self.p, self.board = probe, board
        self.ctx = board.ctx
        self.tpc = probe.tpc
        self._ev: list = []
        self.lines = {d.name: (d.tx_line, d.rx_line) for d in board.devices.values()
                      if getattr(d, "KIND", "") == "usart8251"}
        self._taps = []
        self._adc_dav = {f"{d.name}.dav": d.name for d in board.devices.values()
                         if getattr(d, "KIND", "") == "ad1671"}

    def board_lines(self) -> list[str]:
        names = set(self.ctx.lines)
        for d in self.board.devices.values():
            if getattr(d, "KIND", "") == "usart8251":
                names.update(f"{d.name}.{ln}" for ln in d.LINES)
        names.update(self._adc_dav)
        return sorted(names)

    def regions(self) -> list[str]:
        return [mp.region_name for mp in self.board.mapped]

    def event(self, name: str, value: str, cycle: int | None = None) -> None:
        c = self.ctx.sched.now if cycle is None else cycle
        self._ev.append((c * self.tpc, name, value))

    def access(self, region: str, dev) -> None:
        self.p.chip_select(self.ctx.sched.now * self.tpc, region, self._ev)

    def mux(self, dev) -> None:
        self.event(f"{dev.name}.addr", format(dev.input_no, "b"))
        self.event(f"{dev.name}.en", "1" if dev.enabled else "0")

    def _line(self, cycle, name, level) -> None:
        self.p.line_change(cycle * self.tpc, name, level, self._ev)
        if level and name in self._adc_dav:
            self.event(f"{self._adc_dav[name]}.busy", "0", cycle)

    def _xf(self, n, level) -> None:
        self.event(f"cpu.xf{n}", "z" if level is None else str(level))

    def start(self) -> None:
        for name, level in self.ctx.lines.items():
            self._line(self.ctx.sched.now, name, level)
        for d in self.board.devices.values():
            k = getattr(d, "KIND", "")
            if k == "adg506":
                self.mux(d)
            elif k == "ad1671":
                self.event(f"{d.name}.busy", "1" if d.busy else "0")
        cpu = self.board.cpu
        for n in (0, 1):
            self._xf(n, cpu.xf_output(n))
        self._old_xf = cpu.on_xf
        cpu.on_xf = self._xf
        self.ctx.probe = self._line
        names = set(self.regions())
        for r in self.board.bus.regions:
            if r.device is not None and r.name in names:
                self._taps.append((r, r.device))
                r.device = _Tap(r.device, r.name, self)
        for tx, rx in self.lines.values():
            tx.probing = rx.probing = True

    def take(self) -> list:
        out, self._ev = self._ev, []
        return out

    def take_line(self, uart: str, which: int, until: int, horizon: bool = True):
        for u in self.board.uarts.values():       # the lazy host ends decode up to now first
            u.host.catch_up()
        return self.lines[uart][which].take(until, horizon)

    def stop(self) -> None:
        self.ctx.probe = None
        self.board.cpu.on_xf = self._old_xf
        for r, dev in self._taps:
            r.device = dev
        for tx, rx in self.lines.values():
            tx.probing = rx.probing = False


class _CompiledSource:
    """The compiled core's board: the devices' record in C (emulator/_ccore/devices.c PK_*)."""

    def __init__(self, probe, board):
        self.p, self.board, self.m = probe, board, board.cpu.m
        self._line_names = {lid: n for n, lid in getattr(board, "_line_ids", {}).items()}
        self._regs = list(getattr(board, "_reg_names", []))
        self._mux = {d._i: d.name for d in board.devices.values()
                     if getattr(d, "KIND", "") == "adg506"}
        self._adc = {d._i: d.name for d in board.devices.values()
                     if getattr(d, "KIND", "") == "ad1671"}
        self.lines = {n: self.m.board_usart_lines(d._i) for n, d in board.devices.items()
                      if getattr(d, "KIND", "") == "usart8251"}

    def board_lines(self) -> list[str]:
        return sorted(self._line_names.values())

    def regions(self) -> list[str]:
        return self._regs

    def start(self) -> None:
        self.m.board_probe(True)

    def take(self) -> list:
        from emulator.cpu import IOF_IO, IOF_OUT
        raw = np.frombuffer(self.m.board_take_probes(), dtype=_PROBE)
        out: list = []
        p = self.p
        for tick, sig, value in zip(raw["tick"].tolist(), raw["sig"].tolist(),
                                    raw["value"].tolist()):
            kind, idx = sig >> 16, sig & 0xFFFF
            if kind == PK_LINE:
                name = self._line_names.get(idx)
                if name is not None:
                    p.line_change(tick, name, bool(value), out)
            elif kind == PK_CS:
                if idx < len(self._regs):
                    p.chip_select(tick, self._regs[idx], out)
            elif kind == PK_MUX and idx in self._mux:
                out.append((tick, f"{self._mux[idx]}.addr", format(value & 0xF, "b")))
                out.append((tick, f"{self._mux[idx]}.en", str(value >> 4 & 1)))
            elif kind == PK_ADC and idx in self._adc:
                out.append((tick, f"{self._adc[idx]}.busy", str(value)))
            elif kind == PK_IOF:
                for k in (0, 1):
                    lv = ("1" if value & IOF_OUT[k] else "0") if value & IOF_IO[k] else "z"
                    out.append((tick, f"cpu.xf{k}", lv))
        return out

    def take_line(self, uart: str, which: int, until: int, horizon: bool = True):
        ts, vs, until = self.m.board_take_line(self.lines[uart][which], until, horizon)
        return np.frombuffer(ts, dtype=np.int64).tolist(), list(vs), until

    def stop(self) -> None:
        self.m.board_probe(False)


class BoardProbe:
    """Records a board run's signals into a VcdWriter; `flush()` after each run step (the
    board runner does), `close()` at the end.  The signals and their order are the same for
    both cores (sorted by name within each kind)."""

    def __init__(self, board, path: str | Path, patterns: str | None = None, meter=None):
        self.board = board
        self.meter = meter
        tb = board.timebase
        self.tps = int(tb.ticks_per_s)
        self.tpc = int(tb.ticks_per_cycle)
        spec = board.spec
        self.src = (_CompiledSource if board.core == "c" else _PythonSource)(self, board)
        pins: dict[str, list[int]] = {}
        for pin, ln in spec.interrupts.items():
            pins.setdefault(ln, []).append(int(pin[3:]))
        self._pins = pins
        waits = {r.name: r.wait_states for r in spec.regions}
        self._cs_cycles = {r: 1 + waits.get(r, 0) for r in self.src.regions()}
        self._names: list[str] = []
        self._width: dict[str, int] = {}
        for n in ("cpu.idle", "cpu.tint0", "cpu.int0", "cpu.int1", "cpu.int2", "cpu.int3",
                  "cpu.xf0", "cpu.xf1"):
            self._declare(n)
        self._uarts = sorted(self.src.lines)
        for u in self._uarts:
            self._declare(f"{u}.txd")
            self._declare(f"{u}.rxd")
        for ln in self.src.board_lines():
            self._declare(ln)
        self._led = None
        for name in sorted(board.devices):
            d = board.devices[name]
            kind = getattr(d, "KIND", "")
            if kind == "adg506":
                self._declare(f"{name}.addr", 4)
                self._declare(f"{name}.en")
            elif kind == "ad1671":
                self._declare(f"{name}.busy")
            elif kind == "led_port":
                self._led = (d, self._declare(f"{name}.value", 8))
        for region in sorted(self._cs_cycles):
            self._declare(f"cs.{region}")
        chosen = self._choose(patterns)
        self.w = VcdWriter(open(path, "w", encoding="ascii", newline="\n"),
                           f"board {spec.name}, CLKIN {spec.clock_hz * 2 / 1e6:g} MHz")
        self._index = {}
        for n in self._names:
            if n in chosen:
                self._index[n] = self.w.add(n, self._width[n])
        initial = {}
        for n, k in self._index.items():          # idle levels: pins and selects high, lines mark
            high = n.startswith(("cpu.int", "cs.")) or n.endswith((".txd", ".rxd"))
            initial[k] = "0" if self._width[n] > 1 else ("1" if high else "0")
        self.w.header(initial)
        self._pending: list[tuple[int, str, str]] = []
        self._rank = {n: k for k, n in enumerate(self._names)}
        self._cut = 0
        self._led_seen = 0
        self.src.start()

    def _declare(self, name: str, width: int = 1) -> str:
        self._names.append(name)
        self._width[name] = width
        return name

    def _choose(self, patterns: str | None) -> set[str]:
        if not patterns:
            return set(self._names)
        out: set[str] = set()
        for p in (x.strip() for x in patterns.split(",")):
            if not p:
                continue
            hit = fnmatch.filter(self._names, p)
            if not hit:
                raise VcdError(f"--signals: {p!r} names no signal of this board (they are: "
                               f"{', '.join(self._names)})")
            out.update(hit)
        return out

    # what the sources report, in ticks of the devices' time base
    def line_change(self, tick: int, name: str, level: bool, out: list) -> None:
        out.append((tick, name, "1" if level else "0"))
        for pin in self._pins.get(name, ()):        # the EPLD inverts onto active-low pins
            out.append((tick, f"cpu.int{pin}", "0" if level else "1"))

    def chip_select(self, tick: int, region: str, out: list) -> None:
        n = f"cs.{region}"
        out.append((tick, n, "0"))
        out.append((tick + self._cs_cycles.get(region, 1) * self.tpc, n, "1"))

    def log(self, rows: np.ndarray) -> None:
        """The CPU's budget log (frontend/budget.py: kind, bit, before, after, entry, match)."""
        from emulator.cpu import LOG_IDLE, LOG_INTERRUPT, TINT0
        out = self._pending
        tpc = self.tpc
        for kind, bit, before, after, _entry, match in rows.tolist():
            if kind == LOG_IDLE:                    # the IDLE instruction ran: asleep after it
                out.append((after * tpc, "cpu.idle", "1"))
            elif kind == LOG_INTERRUPT:             # an entry begins: awake from then on
                out.append((before * tpc, "cpu.idle", "0"))
                if bit == TINT0 and match >= 0:
                    out.append((match * tpc, "cpu.tint0", "1"))
                    out.append(((match + TINT0_PULSE_CYCLES) * tpc, "cpu.tint0", "0"))

    def flush(self, cycle: int | None = None, final: bool = False) -> None:
        """Everything up to `cycle` (default: the board's now) goes to the file."""
        now = (self.board.sched.now if cycle is None else cycle) * self.tpc
        cut = now if final else now - 1
        self._pending.extend(self.src.take())
        safe = self._take_lines(cut)                # a receiver still reads the rest
        cut = max(safe, self._cut)                  # what is written is final
        self._cut = cut
        if self.meter is not None:
            self.meter.update(profile=False)        # its log comes to log() (on_log)
        if self._led is not None:
            new = self._led[0].log_since(self._led_seen)
            self._led_seen += len(new)
            self._pending.extend((c * self.tpc, self._led[1], format(v & 0xFF, "b"))
                                 for c, v in new)
        self._write(cut)

    def _take_lines(self, until: int, horizon: bool = True) -> int:
        """Every serial line's steps up to `until` (or its receiver's horizon; horizon=False at
        the run's end: all of them) into the pending changes; the earliest tick reached."""
        safe = until
        for u in self._uarts:
            for which, suffix in ((0, "txd"), (1, "rxd")):
                ts, vs, upto = self.src.take_line(u, which, until, horizon)
                safe = min(safe, upto)
                name = f"{u}.{suffix}"
                self._pending.extend((t, name, str(int(v))) for t, v in zip(ts, vs))
        return safe

    def _write(self, cut: int) -> None:
        if not self._pending:
            return
        # by time, then by signal (a fixed order whatever the core recorded first); stable, so
        # one signal's changes at one instant keep the order they were recorded in
        rank = self._rank
        self._pending.sort(key=lambda e: (e[0], rank.get(e[1], -1)))
        n = bisect.bisect_right(self._pending, cut, key=lambda e: e[0])
        now, self._pending = self._pending[:n], self._pending[n:]
        idx = self._index
        now = [e for e in now if e[1] in idx]
        tps = self.tps
        # exact: ticks * UNITS_PER_S / tps, rounded half up, in integers
        self.w.changes([(t * UNITS_PER_S + tps // 2) // tps for t, _, _ in now],
                       [idx[n] for _, n, _ in now], [v for _, _, v in now])

    def close(self, cycle: int | None = None) -> None:
        self.flush(cycle, final=True)
        # the run is over: the lines' steps up to now, the receivers' horizons aside
        self._take_lines(self.board.sched.now * self.tpc, horizon=False)
        if self._pending:                            # pulses ending after the run: written
            self._write(max(e[0] for e in self._pending))
        self.src.stop()
        self.w.fh.close()
