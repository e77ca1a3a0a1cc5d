"""The board's devices on the compiled core (emulator/_ccore/devices.c), built from a board file.

`build(board)` is what peripherals/board.py's Board does instead of wiring the Python devices when
it runs on the compiled core (emulator.core "c").  It builds the Python devices first, on a
context of their own, only to read what they derive from the board file (tick counts, limits,
fills, the converter's transfer thresholds) - so every number is computed once, by the device
module that owns it - then creates the same devices in C in peripherals/devices.py's build order
(the same order of first line levels and of scheduler events), and gives the Board stand-ins
(`devices`, `uarts`) with the attributes the rest of the project reads: a UART's `host.received`
and `host.feed()`, the LED port's `log`, the converter's `log`.

Violations come back from C as codes and numbers; `REPORTS` turns them into the words of
peripherals/messages.py, the functions the Python devices use, so both cores report alike.
"""
from __future__ import annotations

from fractions import Fraction
from operator import le

from emulator.cabi import RP_DEVICE
from emulator.sched import Scheduler

from . import devices, messages
from .ad1671 import Ad1671
from .adg506 import Adg506
from .baud import BaudPort
from .context import TestContext
from .devices import build_devices
from .ports import LedPort, StatusPort
from .records import BoardError, SerialStream
from .serialline import HostByte, MAX_TICKS, SerialFeedError, stop_length, HOST_OVERSAMPLING
from .timebase import install, whole_hz
from .usart8251 import Usart8251

# The codes devices.c shares with this module, written once here (peripherals/cgen.py writes
# them into emulator/_ccore/gen_devices.h):
#: device register kinds (DK_*)
DK_USART_DATA, DK_USART_CONTROL, DK_BAUD, DK_MUX, DK_ADC_DATA, DK_ADC_START, DK_STATUS, DK_LED, \
    DK_OPEN = range(1, 10)
#: status-port signal codes (SIG_*)
SIGNALS = {("ad1671", "busy"): 1, ("ad1671", "dav"): 2, ("ad1671", "otr"): 3,
           ("usart8251", "txrdy"): 4, ("usart8251", "rxrdy"): 5, ("usart8251", "txempty"): 6,
           ("usart8251", "syndet"): 7}
#: the kinds of the waveforms' record (PK_*, frontend/vcd.py): a board line, a chip select,
#: a multiplexer setting, a conversion's busy, the IOF register
PK_LINE, PK_CS, PK_MUX, PK_ADC, PK_IOF = range(1, 6)
#: a line's parity as devices.c takes it
PARITY_CODES = {"none": 0, "odd": 1, "even": 2}
#: bytes fed in time order after those queued (the compass's words) are appended to the compiled
#: host end's queue; off: the whole queue is handed over again at each feed.  Not a fact of the
#: board: the same queue with less work (tests/peripherals/test_board.py compares both ways)
FEED_APPEND = True
#: device report kinds (RD_*), numbered from emulator.cabi.RP_DEVICE in this order; the numbers
#: each carries are in report_text
DEVICE_REPORTS = ("US_RECOVERY", "US_MODE_STOP", "US_SYNC", "US_DATA_WHILE_FULL", "US_OVERRUN",
                  "US_TXC", "BAUD_READ", "MUX_READ", "ADC_READ_START", "ADC_NOT_VALID",
                  "ADC_WRITE_DATA", "ADC_BUSY", "ADC_MUX_OFF", "ADC_NOT_CONNECTED",
                  "ADC_NOT_SETTLED", "STATUS_WRITE", "LED_READ", "OPEN_READ", "OPEN_WRITE")


def c_codes() -> list[tuple[str, int]]:
    """(C name, value) of every code above."""
    out = [(f"DK_{n}", globals()[f"DK_{n}"]) for n in (
        "USART_DATA", "USART_CONTROL", "BAUD", "MUX", "ADC_DATA", "ADC_START", "STATUS", "LED",
        "OPEN")]
    out += [(f"SIG_{'ADC' if dev == 'ad1671' else 'US'}_{sig.upper()}", code)
            for (dev, sig), code in SIGNALS.items()]
    out += [(f"PARITY_{name.upper()}", code) for name, code in PARITY_CODES.items()]
    out += [(f"PK_{n}", globals()[f"PK_{n}"]) for n in ("LINE", "CS", "MUX", "ADC", "IOF")]
    out += [(f"RD_{name}", RP_DEVICE + i) for i, name in enumerate(DEVICE_REPORTS)]
    return out


class _Recorder(TestContext):
    """The context the throwaway Python devices are built on."""


class _DeviceView:
    """Stand-in for one Python device object (its name and KIND; subclasses add more)."""

    def __init__(self, board, pydev, index):
        self.name = pydev.name
        self.KIND = pydev.KIND
        self._board = board
        self._i = index

    @property
    def _m(self):
        return self._board.cpu.m


class HostView:
    """A UART's host end: what it decoded (HostEnd.received) and its feed (HostEnd.feed)."""

    def __init__(self, board, index, pyhost):
        self._board = board
        self._i = index
        self.settings = pyhost.settings
        self._half_cell = pyhost._half_cell
        self._tps = pyhost._ticks_per_s
        self._parts: list = []          # (times, values, fe, pe) byte strings read so far
        self._n = 0
        # what C has still to send, in its order: (ticks, exact time, feed order, cycle, bytes)
        # records (a fed word one record, its bytes numbered from its feed order on; a byte fed
        # alone a record of one), sorted as tuples: by tick, then exact time, then the order fed
        # (HostTransmitter.feed's stable sort); the first `_head` bytes of the first were sent
        self._queue: list = []
        self._head = 0
        self._seq = 0
        tx = pyhost.transmitter
        self._tb = tx._tb

    def collect(self) -> None:
        """Take what the compiled host end decoded so far (it then frees that room): a long
        run's board runner calls it now and then."""
        self._read()

    def _read(self):
        part = self._board.cpu.m.board_received(self._i, self._n, self._half_cell)
        if part[1]:
            # kept as the chunks read (immutable bytes: snapshots share them; joined on use into
            # read-only arrays, _joined)
            self._parts.append(part)
            self._n += len(part[1])

    def stream(self, uart: str):
        """Everything decoded so far as a peripherals.records.SerialStream."""
        import numpy as np
        self._read()
        parts = self._parts
        if not parts:
            return SerialStream(uart, [], [], [], [])
        if len(parts) > 1 or isinstance(parts[0][0], bytes):
            self._parts = [self._joined(parts)]
        return SerialStream(uart, *self._parts[0])

    @staticmethod
    def _joined(parts: list) -> tuple:
        """The chunks read so far as one: read-only arrays (times, values, framing and parity
        errors) filled a chunk at a time, each chunk let go once copied (a 3-hour run's 9 M
        characters are held once, not twice; a snapshot keeps its own).  One chunk from then on."""
        import numpy as np
        n = sum(len(p[1]) for p in parts)
        out = (np.empty(n, np.float64), np.empty(n, np.uint8), np.empty(n, bool),
               np.empty(n, bool))
        pos = 0
        parts.reverse()
        while parts:
            t, v, fe, pe = parts.pop()
            k = len(v)
            if isinstance(t, bytes):            # as the compiled host end hands them over
                t, v = np.frombuffer(t, np.float64), np.frombuffer(v, np.uint8)
                fe, pe = np.frombuffer(fe, np.uint8) != 0, np.frombuffer(pe, np.uint8) != 0
            for a, x in zip(out, (t, v, fe, pe)):
                a[pos:pos + k] = x
            pos += k
        for a in out:
            a.flags.writeable = False
        return out

    @property
    def received(self) -> list[HostByte]:
        """serialline.HostEnd.received: every character decoded so far, as HostByte."""
        s = self.stream("")
        return [HostByte(float(t), int(v), bool(fe), bool(pe)) for t, v, fe, pe in
                zip(s.times, s.values, s.framing_errors, s.parity_errors)]

    def received_bytes(self) -> bytes:
        return bytes(b.value for b in self.received)

    def feed(self, items, where: str = "feed") -> None:
        """serialline.HostTransmitter.feed: validate, merge with what is still queued, sort by
        tick then exact time (stable), hand the queue to the compiled host end."""
        new = []
        limit = 1 << self.settings.data_bits
        seq = self._seq
        last = known = None              # a word's bytes share one time object: converted once
        for i, item in enumerate(items):
            try:
                t0, b = item
                if t0 is not last:
                    known = None
                    t = Fraction(t0)
            except (TypeError, ValueError, ZeroDivisionError):
                raise SerialFeedError(f"{where}: item {i}: expected (time_s, byte), got {item!r}") \
                    from None
            if known is None:
                known = self._ticks(t, i, where)
                last = t0
            if not isinstance(b, int) or not 0 <= b < limit:
                raise SerialFeedError(f"{where}: item {i}: byte {b!r} does not fit "
                                      f"{self.settings.data_bits} data bits")
            new.append((known[0], known[1], seq, known[2], bytes((b,))))
            seq += 1
        self._seq = seq
        self._push(new)

    def feed_words(self, words, where: str = "feed") -> list[int]:
        """feed() of (time_s, bytes) pairs, each word's bytes at its time, back to back; returns
        each word's tick (Board records what was fed by tick)."""
        new = []
        ticks_out = []
        limit = 1 << self.settings.data_bits
        seq = self._seq
        for i, (t0, word) in enumerate(words):
            if not isinstance(word, (bytes, bytearray)) or (word and max(word) >= limit):
                self._seq = seq
                self.feed([(t0, b) for b in word], where)      # its messages
                seq = self._seq
                ticks_out.append(self._time(t0, i, where)[0])
                continue
            ticks, t, cycle = self._time(t0, i, where)
            ticks_out.append(ticks)
            if word:
                new.append((ticks, t, seq, cycle, bytes(word)))
                seq += len(word)
        self._seq = seq
        self._push(new)
        return ticks_out

    def _time(self, t0, i: int, where: str):
        """(ticks, exact time, cycle) of an item's time, or its SerialFeedError."""
        try:
            t = t0 if type(t0) is Fraction else Fraction(t0)    # (the compass's: as they are)
        except (TypeError, ValueError, ZeroDivisionError):
            raise SerialFeedError(f"{where}: item {i}: expected a time in s, got {t0!r}") from None
        return self._ticks(t, i, where)

    def _ticks(self, t: Fraction, i: int, where: str):
        """(ticks, t, cycle) of an exact time, or the SerialFeedError of a negative one or one
        beyond the time base."""
        tb = self._tb
        if t.numerator < 0:
            raise SerialFeedError(f"{where}: item {i}: negative time {t}")
        ticks = tb.ticks_at_or_after(t)
        if ticks >= MAX_TICKS:
            raise SerialFeedError(f"{where}: item {i}: time {float(t):g} s is beyond the "
                                  f"devices' time base (at most {tb.max_seconds:.0f} s)")
        return ticks, t, t.numerator * tb.clkin_hz // (2 * t.denominator)

    def _push(self, new) -> None:
        """Merge `new` records with what C has not sent yet and hand them over: appended when
        they come after it in order (the compass's words), else the whole queue sorted again."""
        m = self._board.cpu.m
        consumed = m.board_feed_next(self._i)[0]
        q = self._queue
        k = 0
        head = self._head + consumed
        while k < len(q) and head >= len(q[k][4]):
            head -= len(q[k][4])
            k += 1
        pending = q[k:]
        if not new and FEED_APPEND:
            if consumed:                 # (C drops what it sent, as a feed would)
                m.board_feed_append(self._i, consumed, [])
        elif FEED_APPEND and (not pending or pending[-1] <= new[0]) and \
                all(map(le, new, new[1:])):
            m.board_feed_append(self._i, consumed, [(tk, cy, w) for tk, _, _, cy, w in new])
            pending += new
        else:
            # one record per byte (a byte's order: its word's plus its place), sorted as tuples
            flat = [(tk, t, sq + j, cy, w[j:j + 1])
                    for n_, (tk, t, sq, cy, w) in enumerate(pending + new)
                    for j in range(head if n_ == 0 and pending else 0, len(w))]
            flat.sort()
            pending, head = flat, 0
            m.board_feed(self._i, [(tk, cy, w[0]) for tk, _, _, cy, w in flat])
        self._queue = pending
        self._head = head


class UsartView(_DeviceView):
    LINES = Usart8251.LINES

    def __init__(self, board, pydev, index, host_index):
        super().__init__(board, pydev, index)
        self.data_addr = pydev.data_addr
        self.control_addr = pydev.control_addr
        self.config = pydev.config
        self.host = HostView(board, host_index, pydev.host)

    def state(self) -> dict:
        return self._m.board_device_state("usart", self._i)


class AdcView(_DeviceView):
    @property
    def log(self):
        """Every conversion so far (read from the compiled device once each: it then keeps
        only what is not read yet in a snapshot)."""
        got = self.__dict__.setdefault("_log", [])
        got.extend(self._m.board_adc_log(self._i, len(got)))
        return list(got)

    def state(self) -> dict:
        return self._m.board_device_state("adc", self._i)


class LedView(_DeviceView):
    """ports.LedPort's view: its log read from the compiled port once each, kept as (n, 2)
    int64 arrays of (cycle, value) (a 3-hour run's changes cost bytes, not tuples)."""

    def _read(self) -> list:
        import numpy as np
        parts = self.__dict__.setdefault("_log_parts", [])
        n = sum(map(len, parts))
        new = self._m.board_leds(self._i, n)
        if new:
            a = np.array(new, dtype=np.int64).reshape(-1, 2)
            a.flags.writeable = False
            parts.append(a)
        return parts

    def log_since(self, start: int) -> list[tuple[int, int]]:
        """ports.LedPort.log_since: the (cycle, value) changes from the start-th on."""
        out, at = [], 0
        for a in self._read():
            if at + len(a) > start:
                out.extend(map(tuple, a[max(0, start - at):].tolist()))
            at += len(a)
        return out

    def log_array(self):
        """ports.LedPort.log_array: every change as an (n, 2) int64 array (cycle, value)."""
        import numpy as np
        parts = self._read()
        if len(parts) > 1:                  # one part from now on (a snapshot keeps its own)
            a = np.concatenate(parts)
            a.flags.writeable = False
            parts[:] = [a]
        return parts[0] if parts else np.zeros((0, 2), dtype=np.int64)

    @property
    def log(self):
        return self.log_since(0)

    @property
    def value(self) -> int:
        return self._m.board_device_state("led", self._i)["value"]

    def state(self) -> dict:
        return {"value": self.value, "changes": len(self.log_array())}


class MuxView(_DeviceView):
    def state(self) -> dict:
        return self._m.board_device_state("mux", self._i)


class BaudView(_DeviceView):
    def state(self) -> dict:
        return self._m.board_device_state("baud", self._i)


def _ratio(x: float) -> tuple[int, int]:
    a, b = float(x).as_integer_ratio()
    return a, b


def build(board, log_conversions: bool = True, *, no_trace_volts: float,
          trace_from_first_sample: bool):
    """Create the board's devices in the compiled machine of board.cpu (a CCPU) and return
    (mapped, views): mapped as peripherals.devices.build_devices gives it (start, end, device,
    region name) with stand-in devices carrying `c_reg`, views by device name.  The board's
    trace settings come from peripherals.board (NO_TRACE_SENSOR_VOLTS, TRACE_TIME_ORIGIN)."""
    spec = board.spec
    m = board.cpu.m
    tb = board.timebase
    # the Python devices, on their own scheduler with the board's time base: what they derive
    rec = _Recorder(spec.clock_hz)
    install(rec.sched, tb)
    rec.analog = lambda n: 0.0
    mapped_py = build_devices(spec, rec, memories=False)
    pydevs = {mp.device.name: mp.device for mp in mapped_py}

    names: list[str] = []

    def name_of(n: str) -> int:
        names.append(n)
        return len(names) - 1

    open_name = name_of("bus")
    m.board_init(tb.ticks_per_cycle, tb.ticks_per_s, open_name,
                 0xFFFFFFFF if spec.undriven_bits else 0,
                 devices.UNCONNECTED_VOLTS, no_trace_volts)
    line_ids: dict[str, int] = {}

    def line(n: str) -> int:
        if n not in line_ids:
            line_ids[n] = len(line_ids)
        return line_ids[n]

    views: dict[str, _DeviceView] = {}
    index: dict[str, int] = {}
    counts: dict[str, int] = {}
    # peripherals/devices.py _BUILD_ORDER
    order = ("baud", "adg506", "usart8251", "ad1671", "led_port", "status_port")
    columns: list[str] = []
    host_count = 0
    for kind in order:
        for d in spec.devices_of_kind(kind):
            p = pydevs[d.name]
            k = counts.get(kind, 0)
            counts[kind] = k + 1
            index[d.name] = k
            if kind == "baud":
                assert isinstance(p, BaudPort)
                m.board_baud(name_of(p.name), p._osc, p._osc_ticks, p.latch, p._fill)
                views[p.name] = BaudView(board, p, k)
            elif kind == "adg506":
                assert isinstance(p, Adg506)
                ins = []
                for n in range(16):
                    inp = p.config.inputs.get(n)
                    if inp is None:
                        ins.append((0, 0, 0.0, 0.0))
                    elif inp.volts is not None:
                        ins.append((2, 0, float(inp.volts), float(inp.r_source_ohm)))
                    else:
                        if inp.sensor not in columns:
                            columns.append(inp.sensor)
                        ins.append((1, columns.index(inp.sensor), 0.0, float(inp.r_source_ohm)))
                c = p.config
                m.board_mux(name_of(p.name), p._fill, float(c.t_transition_s), float(c.r_on_ohm),
                            float(c.c_load_f), tuple(ins))
                views[p.name] = MuxView(board, p, k)
            elif kind == "usart8251":
                assert isinstance(p, Usart8251)
                c = p.config
                limits = [_ratio(c.txc_max_hz_x1), _ratio(c.txc_max_hz_x16),
                          _ratio(c.txc_max_hz_x64)]
                h = c.host
                baud = whole_hz(h.baud, "host baud")
                hclock = tb.per(HOST_OVERSAMPLING * baud, "host clock")
                hcell = tb.per(baud, "host baud")
                lids = tuple(line(f"{p.name}.{ln}") for ln in Usart8251.LINES)
                m.board_usart(name_of(p.name), p.data_addr, p.control_addr,
                              index[d.refs["baud_clock"]], p._fill, p._recovery,
                              int(c.cts_asserted), int(c.dsr_asserted),
                              int(c.internal_reset_full), tuple(a for a, _ in limits),
                              tuple(b for _, b in limits), hclock, h.data_bits,
                              PARITY_CODES[h.parity], hcell, stop_length(hcell, h.stop_bits), lids)
                views[p.name] = UsartView(board, p, k, host_count)
                host_count += 1
            elif kind == "ad1671":
                assert isinstance(p, Ad1671)
                bottom, lsb, under_at, over_at, twos = p._scalar
                m.board_adc(name_of(p.name), p._fill, p.data_addr, p.start_addr,
                            index[d.refs["mux"]], float(p.lsb), bottom, under_at, over_at,
                            int(twos), p._conv_cycles, line(f"{p.name}.dav"),
                            int(log_conversions))
                views[p.name] = AdcView(board, p, k)
            elif kind == "led_port":
                assert isinstance(p, LedPort)
                m.board_led(name_of(p.name), p._fill, p._mask, p.value)
                views[p.name] = LedView(board, p, k)
            else:
                assert isinstance(p, StatusPort)
                bits = []
                for bit, ref in sorted(d.config.bits.items()):
                    dev, _, sig = ref.partition(".")
                    bits.append((bit, SIGNALS[(spec.devices[dev].kind, sig)], index[dev]))
                m.board_status(name_of(p.name), p._fill, tuple(bits))
                views[p.name] = _DeviceView(board, p, k)
    # interrupt pins (board.py: ctx.line_pins)
    pins: dict[str, list[int]] = {}
    for pin, ln in spec.interrupts.items():
        pins.setdefault(ln, []).append(int(pin[3:]))
    for ln, lid in line_ids.items():
        m.board_line(lid, tuple(pins.get(ln, ())))
    # the trace's sensor columns
    if board.trace is not None and columns:
        import numpy as np
        cols = []
        for c in columns:
            try:
                col = board.trace.channel(c)
            except Exception as e:       # TraceError: no such column
                raise BoardError(str(e)) from None
            cols.append(np.ascontiguousarray(col, dtype=np.float64))
        t = np.ascontiguousarray(board.trace.t, dtype=np.float64)
        m.board_trace(t, tuple(cols), trace_from_first_sample)
    # the bus side: one stand-in per decoded register, as build_devices maps them
    kinds = {("usart8251", "data"): DK_USART_DATA, ("usart8251", "control"): DK_USART_CONTROL,
             ("baud", "divisor"): DK_BAUD, ("adg506", "control"): DK_MUX,
             ("ad1671", "data"): DK_ADC_DATA, ("ad1671", "start"): DK_ADC_START,
             ("status_port", "status"): DK_STATUS, ("led_port", "led"): DK_LED}
    out = []
    for mp in mapped_py:
        dname, _, role = mp.region_name.partition(".")
        dkind = spec.devices[dname].kind
        reg = m.board_reg(kinds[(dkind, role)], index[dname])
        out.append(type(mp)(mp.start, mp.end, _Register(views[dname], reg), mp.region_name))
    board._report_names = names
    #: for waveforms (frontend/vcd.py): the board lines' ids, the register regions by index
    board._line_ids = dict(line_ids)
    board._reg_names = [mp.region_name for mp in mapped_py]
    return out, views


class _Register:
    """What the bus maps at one device register address: the compiled register `c_reg`."""

    def __init__(self, view, reg):
        self.view = view
        self.name = view.name
        self.c_reg = reg

    def read(self, a):                  # only through the compiled machine
        raise AssertionError("a compiled device register is read by the compiled core")

    write = read


class OpenBusRegister(_Register):
    def __init__(self, m):
        self.name = "bus"
        self.c_reg = m.board_reg(DK_OPEN, 0)


def report_text(board, kind: int, device: str, a: int, b: int, x: float, y: float,
                z: float) -> str:
    """The words of device report `kind` (devices.c RD_*) of `device` with its numbers."""
    tb = board.timebase
    r = DEVICE_REPORTS[kind - RP_DEVICE]
    if r == "US_RECOVERY":              # a = gap ticks, b = recovery ticks
        tcy = board.devices[device].config.write_recovery_tcy
        return messages.usart_recovery(tb.seconds(a), tcy, tb.seconds(b))
    if r == "US_TXC":                   # a = divisor, b = factor
        c = board.devices[device].config
        limit = {1: c.txc_max_hz_x1, 16: c.txc_max_hz_x16, 64: c.txc_max_hz_x64}[b]
        baud = board.spec.devices[board.spec.devices[device].refs["baud_clock"]]
        osc = whole_hz(baud.config.osc_hz, "osc_hz")
        return messages.usart_txc(osc / a / 1e3, limit, b)
    return {
        "US_MODE_STOP": lambda: messages.usart_mode_stop(a),           # a = mode byte
        "US_SYNC": messages.usart_sync,
        "US_DATA_WHILE_FULL": lambda: messages.usart_data_while_full(a, b),  # new, held byte
        "US_OVERRUN": lambda: messages.usart_overrun(a, b),            # new, unread byte
        "BAUD_READ": lambda: messages.baud_read(a),                    # a = address
        "MUX_READ": lambda: messages.mux_read(a),
        "ADC_READ_START": lambda: messages.adc_read_start(a),
        "ADC_NOT_VALID": lambda: messages.adc_not_valid(bool(a), b),   # a = busy, b = word
        "ADC_WRITE_DATA": lambda: messages.adc_write_data(a),
        "ADC_BUSY": messages.adc_busy,
        "ADC_MUX_OFF": messages.adc_mux_off,
        "ADC_NOT_CONNECTED": lambda: messages.adc_not_connected(a),    # a = input
        # a = input, x = since (s), y = error (V), z = needed (s)
        "ADC_NOT_SETTLED": lambda: messages.adc_not_settled(x, a, y, z),
        "STATUS_WRITE": lambda: messages.status_write(a, b),           # address, value
        "LED_READ": lambda: messages.led_read(a),
        "OPEN_READ": lambda: messages.open_read(a),
        "OPEN_WRITE": lambda: messages.open_write(a, b),
    }[r]()
