"""The IMU board: the CPU wired to the board file's memories and devices, driven by one scheduler.

    board = Board("peripherals/boards/imu1996.toml", trace="run.csv")   # or a BoardSpec / Trace
    board.load(load_image("fw.out"))          # words into EPROM/RAM (a load, not a violation)
    board.feed("uart1", [(0.001, 0x41)])      # bytes the PC sends, timestamped (seconds)
    result = board.run(0.5)                   # seconds of emulated time from reset
    result.serial["uart1"]                    # [SerialByte(time_s, uart, value, fe, pe), ...]
    result.leds, result.violations

Wiring (peripherals/README.md is the recipe):
- `Scheduler(spec.clock_hz)`: H1 = CLKIN / 2 (SPRU031: one instruction cycle is two CLKIN periods).
- Bus: EPROM/SRAM as the bus's own fast plain memory (EPROM not writable: a bus write is reported as
  a violation and ignored), every device register at its address, each region with the board file's
  wait states (kept on the region for the timing model; see CHARGE_WAIT_STATES).  The C31's own RAM
  blocks and peripherals are mapped by the CPU (emulator.onchip).  Every address left over is the
  open bus: an access is a violation and reads the board's undriven value (UNMAPPED_IS_VIOLATION).
- Interrupts: the board file's [interrupts] table maps a device line to INTn; a line at True asserts
  the pin (the EPLD inverts the active-high device outputs onto the active-low pins), i.e.
  `cpu.set_pin(n, 0)`.
- Analog: multiplexer inputs wired to a sensor read the trace's column of that name at the emulated
  time (linear interpolation, traces.format); fixed inputs read the board file's volts.
- Violations from devices, the bus and the CPU are stamped with the cycle, the emulated time, the PC
  of the instruction being executed and the device name.

Settings (named; the documentation is silent, so these are choices):
  TRACE_TIME_ORIGIN, NO_TRACE_SENSOR_VOLTS, UNMAPPED_IS_VIOLATION, CHARGE_WAIT_STATES.
"""
from __future__ import annotations

import math
import re
from pathlib import Path

from emulator.bus import ADDRESS_MASK, Bus, BusError
from emulator.sched import Scheduler
from emulator.timing import TimingModel, TimingSettings

from . import messages
from .boardspec import DEFAULT_BOARD, BoardSpec, load_board
from .devices import analog_source, build_devices, devices_by_name
# the run's records live in .records (the compiled board fills them too); named here as well
from .records import (BoardError, BoardViolation, LedChange, LedChanges, RunResult, SerialByte,
                      SerialStream)
from .serialline import HostByte
from .timebase import TimeBaseError, timebase_of
from .usart8251 import Usart8251

#: Emulated time 0 (reset) is the trace's first sample ("first-sample"); the alternative "zero"
#: would read the trace at its own t column.  Chosen: "first-sample", so any trace starts at reset.
TRACE_TIME_ORIGIN = "first-sample"
#: Sensor inputs read this many volts when the board runs without a trace (tests of the serial side).
NO_TRACE_SENSOR_VOLTS = 0.0
#: An access to an address no region decodes is a violation (and reads the undriven value) rather
#: than a crash of the emulator.
UNMAPPED_IS_VIOLATION = True
#: Trace rows more than this many seconds behind the time a run step reached give their memory
#: back (Board._release_trace; the devices read the sensors at the present, the multiplexer's
#: settling looks back microseconds): our choice, with a wide margin.
TRACE_RELEASE_LAG_S = 1.0
#: ... and they are given back at most once per this many emulated seconds (each release walks
#: every column; our choice: a 3-hour run holds a few seconds of rows, not all of them)
TRACE_RELEASE_EVERY_S = 4.0
#: Default for Board(timing=...): time the board with the timing model (emulator.timing): wait
#: states of the regions with SWW/WTCNT of 0x808064, pipeline conflicts, the cache.  False counts
#: the instruction table's base cycles only (hand-countable; the tests that count by hand use it).
CHARGE_WAIT_STATES = True

#: the compass's words are handed to its UART's far end this far ahead of the run (s; our
#: choice: one feed per few seconds instead of one per run step; each word is still sent at its
#: own time, so what the board receives does not depend on it)
COMPASS_FEED_AHEAD_S = 5.0

#: violations kept in full; the rest are counted by kind (the device and the message with its
#: numbers taken out), so a runaway firmware costs bounded memory (our choice)
MAX_VIOLATIONS_KEPT = 1000
#: the CPU is stopped after this many violations (the run's halt reason VIOLATION_LIMIT): a
#: firmware writing all over the I/O space or running in unmapped memory (our choice)
STOP_AFTER_VIOLATIONS = 100_000
VIOLATION_LIMIT = "violation-limit"

#: halt reasons of CPU.run() that mean the firmware did something wrong (recorded as violations)
_FAULT_HALTS = ("illegal", "bus-error", "swi", "break")


class OpenBus:
    """Addresses no device decodes: reads return the undriven data-line value."""

    def __init__(self, ctx, undriven: int):
        self.name = "bus"
        self.ctx = ctx
        self._fill = 0xFFFFFFFF if undriven else 0

    def read(self, addr: int) -> int:
        if UNMAPPED_IS_VIOLATION:
            self.ctx.violation(self.name, messages.open_read(addr))
        return self._fill

    def write(self, addr: int, value: int) -> None:
        if UNMAPPED_IS_VIOLATION:
            self.ctx.violation(self.name, messages.open_write(addr, value))


_NUMBERS = re.compile(r"0x[0-9A-Fa-f]+|[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


class BoardContext:
    """The ctx every device sees (peripherals/context.py): sched, violation, set_line, analog."""

    def __init__(self, sched: Scheduler, keep: int = MAX_VIOLATIONS_KEPT,
                 stop_after: int = STOP_AFTER_VIOLATIONS):
        self.sched = sched
        self.cpu: CPU | None = None
        self.violations: list[BoardViolation] = []
        self.keep = keep
        self.stop_after = stop_after
        self.violation_count = 0
        self.dropped: dict[str, int] = {}
        self.on_limit = None              # called once when stop_after is reached
        self.lines: dict[str, bool] = {}
        self.line_pins: dict[str, list[int]] = {}    # line name -> INT pin numbers
        #: called (cycle, line, level) when a line changes, while a waveform recorder listens
        self.probe = None
        self.analog = lambda n: 0.0

    def violation(self, device_name: str, what: str) -> None:
        cyc = self.sched.now
        pc = self.cpu.pc_of_current_instruction if self.cpu is not None else 0
        self.violation_at(device_name, what, cyc, pc)

    def violation_at(self, device_name: str, what: str, cycle: int, pc: int) -> None:
        """A violation stamped with the cycle and PC it happened at (the compiled core reports
        them after the fact)."""
        self.violation_count += 1
        if len(self.violations) < self.keep:
            self.violations.append(BoardViolation(cycle, cycle / self.sched.clock_hz,
                                                  pc & ADDRESS_MASK, device_name, what))
        else:
            kind = f"{device_name}: {_NUMBERS.sub('#', what)}"
            self.dropped[kind] = self.dropped.get(kind, 0) + 1
        if self.violation_count == self.stop_after and self.on_limit is not None:
            self.on_limit(f"{self.violation_count} violations")

    def set_line(self, line_name: str, level: bool) -> None:
        level = bool(level)
        if self.probe is not None and self.lines.get(line_name) is not level:
            self.probe(self.sched.now, line_name, level)
        self.lines[line_name] = level
        if self.cpu is not None:
            for n in self.line_pins.get(line_name, ()):
                self.cpu.set_pin(n, 0 if level else 1)       # True = asserted = pin low

    def apply_all_lines(self) -> None:
        for name, level in self.lines.items():
            self.set_line(name, level)


def sensor_columns(spec: BoardSpec) -> tuple[str, ...]:
    """The trace columns the board's multiplexers are wired to (the paper's board: the six
    voltages)."""
    names: list[str] = []
    for mux in spec.devices_of_kind("adg506"):
        for inp in mux.config.inputs.values():
            if inp.sensor is not None and inp.sensor not in names:
                names.append(inp.sensor)
    return tuple(names)


def compass_warnings(spec: BoardSpec, trace, plugged: bool) -> list[str]:
    """A compass plugged in whose trace gives it no heading: it stays silent."""
    from traces.format import MAG_COLUMNS
    if not plugged or trace is None:
        return []
    cols = trace.columns                   # presence only: a 3-hour column is not scanned
    if "true_yaw" in cols or all(c in cols for c in MAG_COLUMNS):
        return []
    return [f"{trace.path or 'trace'}: the compass on {spec.compass.uart} needs mag_x, mag_y, "
            f"mag_z or true_yaw and the trace has neither: it sends nothing (--compass off "
            f"unplugs it)"]


def range_warnings(spec: BoardSpec, trace) -> list[str]:
    """One line per trace column that goes beyond its converter's input range anywhere (AD1671
    Table III: OTR set, the code clipped at 0 or 4095, as the chip does), with the first time and
    the extreme value; [] when every sample is inside.  The devices convert what the multiplexer
    passes, so this is what the firmware will see clipped."""
    import numpy as np

    from traces.cache import release_rows

    from .ad1671 import RANGES, otr_thresholds
    if trace is None:
        return []
    t0 = float(trace.t[0]) if TRACE_TIME_ORIGIN == "first-sample" else 0.0
    out = []
    for adc in spec.devices_of_kind("ad1671"):
        rng = adc.config.range_name
        under, over = otr_thresholds(rng)
        mux = spec.devices.get(adc.refs.get("mux", ""))
        muxes = [mux] if mux is not None else spec.devices_of_kind("adg506")
        for m in muxes:
            for inp in m.config.inputs.values():
                if inp.sensor is None or inp.sensor not in trace.columns:
                    continue
                col = trace.columns[inp.sensor]
                bad = np.flatnonzero((col <= under) | (col >= over))
                if len(bad):
                    lo, hi = float(col.min()), float(col.max())
                    bottom, top = RANGES[rng]
                    out.append(f"{inp.sensor} beyond {adc.name}'s {bottom:g}..{top:g} V input range"
                               f" in {len(bad)} samples from t = {float(trace.t[bad[0]]) - t0:.6f}"
                               f" s (min {lo:.4g} V, max {hi:.4g} V): clipped, OTR set")
                release_rows(col, len(col), rewind=True)   # the run reads it again
    return out


def _load_trace(trace, columns=()):
    """The trace as the board needs it: `t` and the six voltages (always read and validated) and
    any other sensor column in `columns`, float64.  The truth columns are not read here (the front
    end reads them for its report: frontend/board_run.py)."""
    if trace is None:
        return None
    from traces.format import Trace, TraceError, read_trace
    if isinstance(trace, Trace):
        return trace
    try:
        return read_trace(trace, columns=columns)
    except TraceError as e:
        raise BoardError(str(e)) from None
    except OSError as e:
        raise BoardError(f"{trace}: cannot read the trace: {e.strerror}") from None


class Board:
    """See the module docstring.  `spec`: a BoardSpec or a board file path (default: the paper's
    board); `trace`: a traces.format.Trace, a trace file path, or None (sensors read
    NO_TRACE_SENSOR_VOLTS)."""

    def __init__(self, spec: BoardSpec | str | Path = DEFAULT_BOARD, trace=None,
                 mode: str = "microprocessor", timing: bool = CHARGE_WAIT_STATES,
                 core: str | None = None, log_conversions: bool = True,
                 max_violations: int = MAX_VIOLATIONS_KEPT,
                 stop_after_violations: int = STOP_AFTER_VIOLATIONS, compass: bool | None = None):
        from emulator.core import CoreError, make_cpu, resolve
        if not isinstance(spec, BoardSpec):
            from .boardspec import BoardSpecError
            try:
                spec = load_board(spec)
            except BoardSpecError as e:
                raise BoardError(str(e)) from None
        try:
            #: "c" (the compiled core and devices, peripherals/cboard.py) or "python"
            self.core = resolve(core)
        except CoreError as e:
            raise BoardError(str(e)) from None
        self.spec = spec
        cs = spec.compass
        if compass and cs is None:
            raise BoardError(f"{spec.path}: --compass on: the board file connects no compass "
                             f"(no [compass] table)")
        #: the compass at the far end of its UART (peripherals/tcm2.py), or None: on when the
        #: board file connects one, unless compass=False
        self.compass_spec = cs if cs is not None and (compass if compass is not None
                                                      else cs.connected) else None
        columns = sensor_columns(spec)
        if self.compass_spec is not None:
            from .tcm2 import Tcm2
            columns = (*columns, *Tcm2.columns_wanted())
        self.trace = _load_trace(trace, columns)
        self.sched = Scheduler(spec.clock_hz)
        self.ctx = ctx = BoardContext(self.sched, max_violations, stop_after_violations)
        self.bus = Bus(unmapped="error")
        # the CPU maps its own RAM blocks and peripheral bus (emulator.onchip)
        self.cpu = make_cpu(self.bus, self.sched, mode=mode, core=self.core)
        self.cpu.on_violation = lambda what: ctx.violation("cpu", what)
        ctx.on_limit = lambda detail: self.cpu.request_stop(VIOLATION_LIMIT, detail)
        # bus.on_report: writes to the EPROM (its message names the region and the PC)
        self.bus.on_report = lambda msg: ctx.violation("bus", msg)
        if self.core == "c":
            # the compiled machine's own event queue; its reports carry their cycle and PC
            self.sched = ctx.sched = self.cpu.sched
            self.cpu.on_violation_at = lambda what, c, pc: ctx.violation_at("cpu", what, c, pc)
            self.bus.on_report_at = lambda msg, c, pc: ctx.violation_at("bus", msg, c, pc)
            self.cpu.on_device_report = self._device_report
        self._samplers: dict[str, object] = {}
        ctx.analog = analog_source(spec, self._sensor_volts)
        for m in spec.memories:
            if m.kind == "internal":
                continue                  # the C31's own RAM: mapped by the CPU
            self.bus.map(m.start, m.end, None, m.name, wait_states=m.wait_states,
                         writable=(m.kind == "sram"), external=True, kind=m.kind)
        waits = {r.name: r.wait_states for r in spec.regions}
        try:
            if self.core == "c":
                from . import cboard
                from .devices import board_timebase
                from .timebase import install
                #: the devices' integer time base (peripherals/timebase.py)
                self.timebase = install(self.sched, board_timebase(spec))
                self.mapped, views = cboard.build(
                    self, log_conversions, no_trace_volts=NO_TRACE_SENSOR_VOLTS,
                    trace_from_first_sample=TRACE_TIME_ORIGIN == "first-sample")
            else:
                self.mapped = build_devices(spec, ctx, memories=False)
                self.timebase = timebase_of(self.sched)
        except TimeBaseError as e:
            raise BoardError(f"{spec.path}: {e}") from None
        for mp in self.mapped:
            self.bus.map(mp.start, mp.end, mp.device, mp.region_name,
                         wait_states=waits[mp.region_name], external=True)
        if self.core == "c":
            from .cboard import OpenBusRegister
            self._map_open_bus(OpenBusRegister(self.cpu.m))
        else:
            self._map_open_bus(OpenBus(ctx, spec.undriven_bits))
        if timing:
            # the timing model: pipeline conflicts, the regions' RDY wait states combined with the
            # firmware's SWW/WTCNT, the instruction cache (emulator/timing.py)
            self.cpu.timing = TimingModel(TimingSettings())
        if self.core == "c":
            self.devices = views
            self.uarts = {n: d for n, d in views.items() if d.KIND == "usart8251"}
            self.cpu.m.board_apply_lines()
        else:
            self.devices = devices_by_name(self.mapped)
            self.uarts = {n: d for n, d in self.devices.items() if isinstance(d, Usart8251)}
            for pin, line in spec.interrupts.items():
                ctx.line_pins.setdefault(line, []).append(int(pin[3:]))   # "INT2" -> 2
            ctx.cpu = self.cpu
            ctx.apply_all_lines()
        self.compass = None
        self._compass_fed_to = -1.0       # feed_compass: the words before this time are fed
        self._fed: dict[str, list] = {}
        if self.compass_spec is not None:
            from .tcm2 import Tcm2
            self._uart(self.compass_spec.uart)
            self.compass = Tcm2(self.compass_spec, self.trace)
        self._reset_done = False
        self._released_at = 0.0           # _release_trace: the time it last gave rows back

    def _device_report(self, kind, cycle, pc, a, b, c, x, y, z) -> None:
        """A violation of a compiled device (peripherals/cboard.py gives its words)."""
        from .cboard import report_text
        name = self._report_names[c]
        self.ctx.violation_at(name, report_text(self, kind, name, a, b, x, y, z), cycle, pc)

    # -- construction helpers ------------------------------------------------------------------
    def _map_open_bus(self, open_bus: OpenBus) -> None:
        a = 0
        for r in list(self.bus.regions):
            if r.start > a:
                self.bus.map(a, r.start - 1, open_bus, "unmapped", external=True)
            a = r.end + 1
        if a <= ADDRESS_MASK:
            self.bus.map(a, ADDRESS_MASK, open_bus, "unmapped", external=True)

    def _sensor_volts(self, sensor: str) -> float:
        if self.trace is None:
            return NO_TRACE_SENSOR_VOLTS
        f = self._samplers.get(sensor)
        if f is None:
            try:
                f = self._samplers[sensor] = self.trace.sampler(sensor)
            except Exception as e:           # TraceError: no such column
                raise BoardError(str(e)) from None
            self._trace_span = float(self.trace.t[0]), float(self.trace.t[-1])
        t = self.sched.now / self.sched.clock_hz
        t0, t1 = self._trace_span           # (a trace's times never change)
        if TRACE_TIME_ORIGIN == "first-sample":
            t += t0
        # run() refuses runs longer than the trace; the end cycle is rounded up, so the last
        # conversion may lie a fraction of a cycle past the last sample
        return f(min(t, t1))

    # -- loading and feeding --------------------------------------------------------------------
    def load(self, image) -> None:
        """Program an emulator.image.Image into the board's memories (ROM included: a load is not
        a violation); a word outside every memory is a BoardError naming the image and section."""
        for s in image.sections:
            if s.bss:
                continue
            k = 0
            while k < len(s.words):             # a memory's run of the section's words at once
                a = s.address + k
                r = self.bus.region_at(a & ADDRESS_MASK)
                if r is None or r.device is not None:
                    where = "no memory" if r is None or r.name == "unmapped" else r.name
                    raise BoardError(f"{image.source}: section {s.name}: word {k} at 0x{a:06X} "
                                     f"is not in a memory of board {self.spec.name} ({where})")
                run = min(len(s.words) - k, r.end - (a & ADDRESS_MASK) + 1)
                try:
                    self.bus.load(a & ADDRESS_MASK, s.words[k:k + run])
                except BusError as e:
                    raise BoardError(f"{image.source}: section {s.name}: {e}") from None
                k += run

    def feed(self, uart: str, items, where: str = "feed") -> None:
        """Bytes the far end of `uart` sends: (time_s, byte) pairs."""
        items = list(items)
        self._uart(uart).host.feed(items, where)
        self._record_fed(uart, items)

    def _record_fed(self, uart: str, items) -> None:
        """Keep what was fed (each byte's start tick, the host transmitter's rule: the tick at or
        after its time) for `received_stream`; a word's bytes share one time object, so it is
        converted once."""
        import numpy as np
        if not items:
            return
        at = self.timebase.ticks_at_or_after
        ks = []
        last, k = None, None
        for t, _ in items:
            if t is not last:
                k = at(t)
                last = t
            ks.append(k)
        ticks = np.array(ks, dtype=np.int64)
        values = np.array([b for _, b in items], dtype=np.uint8)
        self._fed.setdefault(uart, []).append((ticks, values))

    def _record_fed_words(self, uart: str, words, ticks: list[int]) -> None:
        """_record_fed of (time_s, bytes) words the host end took (bytes each) at their ticks
        (one per word, as the host end computed them), a word's tick repeated for its bytes."""
        import numpy as np
        sizes = [len(w) for _, w in words]
        if not any(sizes):
            return
        ticks = np.repeat(np.array(ticks, dtype=np.int64), sizes)
        values = np.frombuffer(b"".join(bytes(w) for _, w in words), dtype=np.uint8).copy()
        self._fed.setdefault(uart, []).append((ticks, values))

    def received_stream(self, uart: str, until_s: float | None = None) -> SerialStream:
        """What the far end of `uart` sent, each byte at the end of its stop bit: the items in
        the transmitter's order (by start tick, stable), back to back when one is due while the
        previous is on the wire (serialline.HostTransmitter; tested against it)."""
        import numpy as np

        from .serialline import stop_length
        parts = self._fed.get(uart, [])
        if not parts:
            return SerialStream(uart, [], [], [], [])
        ticks = np.concatenate([p[0] for p in parts])
        values = np.concatenate([p[1] for p in parts])
        if (ticks[1:] < ticks[:-1]).any():      # (fed in order, as the compass's are: kept)
            order = np.argsort(ticks, kind="stable")
            ticks, values = ticks[order], values[order]
        st = self._uart(uart).host.settings
        cell = self.timebase.per(int(st.baud), "host baud")
        length = (1 + st.data_bits + (st.parity != "none")) * cell + stop_length(cell,
                                                                               st.stop_bits)
        # end_i = max(start_i, end_(i-1)) + length: a running maximum after removing i x length
        # (in place: a 3-hour run's compass sends 4 M bytes)
        k = np.arange(len(ticks), dtype=np.int64)
        k *= length
        ends = ticks
        ends -= k
        np.maximum.accumulate(ends, out=ends)
        k += length
        ends += k
        del k
        times = ends / self.timebase.ticks_per_s
        if until_s is not None:                  # only what ended by then (as the host ends)
            keep = ends <= self.timebase.ticks_of_cycle(self.sched.cycles(until_s))
            times, values = times[keep], values[keep]
        n = len(times)
        return SerialStream(uart, times, values, np.zeros(n, bool), np.zeros(n, bool))

    def _uart(self, name: str) -> Usart8251:
        try:
            return self.uarts[name]
        except KeyError:
            raise BoardError(f"board {self.spec.name} has no UART {name!r} "
                             f"(it has {', '.join(self.uarts) or 'none'})") from None

    # -- running --------------------------------------------------------------------------------
    def reset(self) -> None:
        self.cpu.reset()
        self._reset_done = True

    def run(self, seconds: float, collect: bool = True) -> RunResult | str | None:
        """Run until `seconds` of emulated time after reset (resetting first if not done).  A CPU
        halt (IDLE with nothing enabled, an illegal instruction, ...) stops the firmware, but the
        devices keep running to the end (a character on the wire still arrives).  Returns the
        RunResult so far, or with collect=False only the halt reason (None: ran to the end),
        which a caller running in steps uses until its last step."""
        if not seconds >= 0:
            raise BoardError(f"run time must be >= 0 s, not {seconds!r}")
        if self.trace is not None and seconds > self.trace.duration + 1e-12:
            raise BoardError(f"{self.trace.path or 'trace'}: covers {self.trace.duration:g} s, "
                             f"shorter than the {seconds:g} s asked for")
        if not self._reset_done:
            self.reset()
        if seconds == math.inf:
            raise BoardError("run time must be a finite number of seconds, not inf")
        end = self.sched.cycles(seconds)
        try:                                     # ticks must stay below 2**62 (int64 in C)
            self.timebase.check(self.timebase.ticks_of_cycle(end), f"a run of {seconds:g} s")
        except TimeBaseError as e:
            raise BoardError(f"board {self.spec.name}: {e}") from None
        halt = None
        self.feed_compass(seconds)              # its words due before the end of this run
        if end > self.cpu.cycles:
            halt = self.cpu.run(end - self.cpu.cycles)
        self._release_trace(seconds)
        if halt is not None:
            if halt in _FAULT_HALTS:
                detail = self.cpu.last_halt[1] if self.cpu.last_halt else ""
                self.ctx.violation("cpu", f"firmware stopped: {halt}" +
                                   (f" ({detail})" if detail else ""))
            if self.sched.now < end:
                self.sched.run_due(end)
            self.cpu.cycles = max(self.cpu.cycles, end)
        return self.result(seconds, halt) if collect else halt

    def feed_compass(self, seconds: float) -> None:
        """The compass's words due before `seconds` (run() calls it; the debugger before it
        steps or runs the CPU itself), handed over COMPASS_FEED_AHEAD_S at a time."""
        if self.compass is not None and seconds > self._compass_fed_to:
            self._compass_fed_to = seconds + COMPASS_FEED_AHEAD_S
            words = self.compass.words_until(self._compass_fed_to)
            if words:
                self.feed_words(self.compass_spec.uart, words, where=self.compass_spec.part)

    def feed_words(self, uart: str, words, where: str = "feed") -> None:
        """feed() of (time_s, bytes) pairs: each word's bytes at its time, back to back (the same
        as feeding every byte at the word's time; the compiled host end takes them a word at a
        time)."""
        host = self._uart(uart).host
        if hasattr(host, "feed_words"):
            self._record_fed_words(uart, words, host.feed_words(words, where))
        else:
            self.feed(uart, [(t, b) for t, w in words for b in w], where)

    def advance(self, end_cycle: int):
        """Run the CPU and the devices up to `end_cycle`, or until the CPU halts (the reason is
        returned; None: reached).  Unlike run(), a halt is not recorded as a violation: the
        debugger stops the CPU this way (breakpoints, watchpoints)."""
        if not self._reset_done:
            self.reset()
        self.feed_compass(end_cycle / self.sched.clock_hz)
        if end_cycle > self.cpu.cycles:
            return self.cpu.run(end_cycle - self.cpu.cycles)
        return None

    def _release_trace(self, seconds: float) -> None:
        """Give back the memory of the trace rows more than TRACE_RELEASE_LAG_S behind the time
        reached (cache columns only: traces.cache.release_rows; a row used again is read from the
        file again), so a run of hours holds about a step of the trace, not all of it."""
        tr = self.trace
        if tr is None or seconds < TRACE_RELEASE_LAG_S or \
                seconds < self._released_at + TRACE_RELEASE_EVERY_S:
            return
        self._released_at = seconds
        import numpy as np

        from traces.cache import release_rows
        t0 = float(tr.t[0]) if TRACE_TIME_ORIGIN == "first-sample" else 0.0
        row = int(np.searchsorted(tr.t, t0 + seconds - TRACE_RELEASE_LAG_S))
        release_rows(tr.t, row)
        for c in tr.columns.values():
            release_rows(c, row)

    # -- results --------------------------------------------------------------------------------
    def serial(self, uart: str) -> SerialStream:
        host = self._uart(uart).host
        if self.core == "c":
            return host.stream(uart)
        return SerialStream.of(uart, host.received)

    def result(self, seconds: float, halt: str | None = None) -> RunResult:
        import numpy as np
        logs = [d.log_array() for d in self.devices.values()
                if getattr(d, "KIND", None) == "led_port"]
        log = np.concatenate(logs) if len(logs) > 1 else logs[0] if logs else \
            np.zeros((0, 2), dtype=np.int64)
        if len(logs) > 1:                        # by cycle, the ports in order on a tie
            log = log[np.argsort(log[:, 0], kind="stable")]
        leds = LedChanges(log[:, 0], log[:, 1], self.sched.clock_hz)
        state = None
        if halt is not None:
            from emulator.isa import REG_NAMES
            state = {"pc": self.cpu.pc, **{n: self.cpu.reg(n) for n in REG_NAMES}}
        return RunResult(seconds, self.cpu.cycles, self.cpu.instructions, halt,
                         {n: self.serial(n) for n in self.uarts}, leds,
                         list(self.ctx.violations), self.ctx.violation_count,
                         dict(self.ctx.dropped), state,
                         {n: self.received_stream(n, seconds) for n in self.uarts if n in self._fed})


def _serial_byte(uart: str, b: HostByte) -> SerialByte:
    return SerialByte(b.time_s, uart, b.value, b.framing_error, b.parity_error)
