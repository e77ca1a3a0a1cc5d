"""Intel 8251A USART, asynchronous mode, driven by emulated time.

Sources: the 8251A data sheet (Intel, "8251A Programmable Communication Interface": mode/command/status
formats, the asynchronous receive and transmit descriptions, A.C. characteristics and their notes) and,
for behaviour the data sheet leaves open, MAME src/devices/machine/i8251.cpp.

Addressing: C/D = 0 is the data register, C/D = 1 the control register (write: mode, sync characters,
command; read: status).  The board wires C/D to A0; the board file gives both word addresses.  The chip
drives D7-D0 only; the upper 24 bits of the 32-bit bus read as the board's undriven value.

Sequence (data sheet "Programming the 8251A"): after reset the first control write is the mode
instruction; in synchronous mode one or two sync characters follow; every later control write is a
command, until a command with IR (internal reset) returns the chip to expecting a mode instruction.
This makes the 00 00 00 40 software reset work from any state: whatever the chip expected, three zero
bytes leave it expecting a command, and 40 is the internal reset.

Transmitter: one holding register (the "data bus buffer") and one shift register.  A byte written
while the shift register is idle moves to it on the next TxC edge; a byte written while a character
is on the wire waits in the holding register until that character's last stop bit ends, then follows
back to back.  Status TxRDY = holding register empty (data sheet: the status bit is not conditioned by
TxEN or CTS; the TxRDY pin is TxRDY * TxEN * CTS); TxEMPTY = holding and shift register both empty.
A character is 1 start + 5-8 data (LSB first) + parity + 1/1.5/2 stop bit cells of
factor * TxC periods.  Writing data while TxRDY = 0 is a violation (the held byte is lost: the new byte
replaces it).

Receiver: samples RxD with the RxC clock (same BAUD divisor) via serialline.AsyncReceiver: start bit
on the first RxC edge that sees RxD low, re-checked at its centre (x16, x64), then one sample per cell;
only one stop bit is checked whatever the mode says (data sheet).  The character is loaded into the
receive buffer and RxRDY set right after the stop-bit sample; if RxRDY was still set the previous
character is lost and OE set (also reported as a violation: the firmware read too late).  PE/FE are
set with the character and stay until a command with ER.  SYNDET/BRKDET (async: break detect) goes high
when RxD stays low through two consecutive character frames and low when RxD returns to mark.
The RxRDY pin is masked while RxE = 0 (as MAME does).

Write recovery: the data sheet's A.C. note 4 requires 8 tCY between writes in asynchronous mode
(tCY = the 8251A CLK period); a closer write is a violation (`write_recovery_tcy`; 0 disables it) and
is still performed.  Synchronous mode itself is not modelled: enabling the transmitter or receiver in
sync mode is a violation.

Time: ticks of the board's time base (peripherals/timebase.py; the CLK period and the BAUD port's
TxC are whole numbers of ticks); an event "ready at tick t" fires at the first cycle at or after t.
"""
from __future__ import annotations

from dataclasses import dataclass, field

from . import messages
from .serialline import (AsyncReceiver, HostEnd, LineSettings, ReceivedChar, SerialLine,
                         frame_shape, stop_length)
from . import messages
from .serialline import timebase_rates as host_timebase_rates
from .timebase import timebase_of, whole_hz

#: the transmitter's planned events it remembers (to cancel them at a reset) before it forgets
#: those that fired: a character plans two (our choice: any bound of a few characters will do)
TX_EVENTS_KEPT = 16

# Status byte (data sheet "Status Read Format")
ST_TXRDY = 0x01
ST_RXRDY = 0x02
ST_TXEMPTY = 0x04
ST_PE = 0x08
ST_OE = 0x10
ST_FE = 0x20
ST_SYNDET = 0x40      # SYNDET/BRKDET
ST_DSR = 0x80

# Command instruction (data sheet "Command Instruction Format")
CMD_TXEN = 0x01
CMD_DTR = 0x02
CMD_RXE = 0x04
CMD_SBRK = 0x08
CMD_ER = 0x10
CMD_RTS = 0x20
CMD_IR = 0x40
CMD_EH = 0x80

# Mode instruction, asynchronous (data sheet "Mode Instruction Format"):
# [1:0] baud rate factor (00 = synchronous mode), [3:2] character length 5..8,
# [4] parity enable, [5] even parity, [7:6] stop bits (00 invalid)
BAUD_FACTORS = {0b01: 1, 0b10: 16, 0b11: 64}
STOP_BITS = {0b01: 1, 0b10: 1.5, 0b11: 2}


@dataclass(frozen=True)
class UsartConfig:
    clk_hz: float = 2_457_600          # the 8251A's CLK input (sets tCY for the recovery rule)
    write_recovery_tcy: int = 8        # data sheet A.C. note 4 (async); 0 = not checked
    cts_asserted: bool = True          # CTS tied active on the board (no hardware handshake)
    dsr_asserted: bool = False         # DSR input not driven: status bit 7 reads 0
    # Data sheet: IR "returns the 8251A to mode instruction format"; it is silent about the other
    # state.  True: IR does what the RESET pin does (command, buffers, flags cleared).  False: only
    # the mode state changes (MAME's reading).
    internal_reset_full: bool = True
    # Maximum TxC/RxC frequency per baud factor (data sheet A.C. characteristics, fTx/fRx)
    txc_max_hz_x1: float = 64_000
    txc_max_hz_x16: float = 310_000
    txc_max_hz_x64: float = 615_000
    host: LineSettings = field(default_factory=lambda: LineSettings(9600))


def timebase_rates(name: str, config: UsartConfig) -> list[tuple[str, int]]:
    """What the time base needs for this 8251A: its CLK (write recovery) and its host end."""
    clk = whole_hz(config.clk_hz, f"[devices.{name}] clk_hz")
    return [(f"[devices.{name}] clk_hz", clk)] + host_timebase_rates(f"[devices.{name}]",
                                                                     config.host)


class Usart8251:
    KIND = "usart8251"
    REGISTERS = ("data", "control")
    LINES = ("txrdy", "rxrdy", "txempty", "syndet")
    #: the output pins' levels before the first drive: none (every pin is driven then)
    _UNDRIVEN = (None,) * len(LINES)
    SIGNALS = LINES

    def __init__(self, name: str, ctx, data_addr: int, control_addr: int, baud,
                 config: UsartConfig = UsartConfig(), undriven: int = 0):
        self.name = name
        self.ctx = ctx
        self.sched = ctx.sched
        self.data_addr = data_addr
        self.control_addr = control_addr
        self.baud = baud
        self.config = config
        self._fill = 0xFFFFFF00 if undriven else 0
        tb = self._tb = timebase_of(self.sched)
        self._tpc = tb.ticks_per_cycle
        #: write recovery, ticks (n tCY of the CLK input)
        self._recovery = config.write_recovery_tcy * tb.per(config.clk_hz,
                                                            f"[devices.{name}] clk_hz")
        #: the 8251A's TxD (to the host) and RxD (from the host)
        self.tx_line = SerialLine(f"{name}.txd", tb)
        self.rx_line = SerialLine(f"{name}.rxd", tb)
        self.receiver = AsyncReceiver(self.sched, self.rx_line, self._on_rx_char, self._on_rx_mark)
        #: the far end of the line pair, decoding and feeding at its own settings
        self.host = HostEnd(self.sched, self.tx_line, self.rx_line, config.host)
        baud.attach(self)
        self._pins: tuple[bool, ...] | None = None          # levels of LINES, as last driven
        self._line_names = tuple(f"{name}.{line}" for line in self.LINES)
        self._last_write: int | None = None
        self._txc_reported = None
        self._txc_checked = None
        self._sync_reported = False
        self._tx_events: list = []
        self._reset()

    def attach_host(self, settings: LineSettings) -> HostEnd:
        """Replace the far end by one at other line settings (e.g. from the command line); what the
        old host had received stays in the old object.  The new baud's 16x clock must be a whole
        number of ticks of the board's time base (TimeBaseError naming it otherwise: the standard
        rates that divide the board's hosts' do)."""
        for what, hz in host_timebase_rates(f"{self.name}: attach_host:", settings):
            self._tb.per(hz, what)            # before anything changes
        old = self.host
        old.close()
        self.host = HostEnd(self.sched, self.tx_line, self.rx_line, settings)
        return self.host

    # -- time (ticks) ---------------------------------------------------------------------------
    def _now(self) -> int:
        return self.sched.now * self._tpc

    def _cycle(self, t: int) -> int:
        """The first cycle at or after tick t."""
        return -(-t // self._tpc)

    # -- reset ----------------------------------------------------------------------------------
    def reset(self) -> None:
        """The RESET pin."""
        self._reset()

    def _reset(self) -> None:
        now = self._now()
        for ev in self._tx_events:
            self.sched.cancel(ev)
        self._tx_events = []
        self.tx_line.set_break_at(now, False)
        self.tx_line.release_at(now)          # TxD marks at reset (data sheet)
        self.receiver.disable()
        self._expect = "mode"                 # mode | sync1 | sync2 | command
        self._sync_mode = False
        self._factor = None                   # None until an async mode instruction
        self._data_bits = 8
        self._parity = "none"
        self._stop_bits = 1
        self._cmd = 0
        self._holding: int | None = None      # byte in the holding register
        self._hold_plan = None                # (start, end, transfer event, end event) once planned
        self._tx_busy_until = now             # end of the last character planned on TxD
        self._rx_buf = 0
        self._st = ST_TXRDY | ST_TXEMPTY
        self._prev_all_space = False
        self._update_pins()

    # -- bus side -------------------------------------------------------------------------------
    def read(self, addr: int) -> int:
        if addr == self.data_addr:
            self._st &= ~ST_RXRDY
            self._update_pins()
            return self._rx_buf | self._fill
        if addr == self.control_addr:
            return self.status() | self._fill
        raise KeyError(f"{self.name}: 0x{addr:06X} is not one of its registers")

    def write(self, addr: int, value: int) -> None:
        value &= 0xFF
        now = self.sched.now
        if self._last_write is not None and self._recovery:
            gap = (now - self._last_write) * self._tpc
            if gap < self._recovery:
                tb = self._tb
                self.ctx.violation(self.name, messages.usart_recovery(
                    tb.seconds(gap), self.config.write_recovery_tcy, tb.seconds(self._recovery)))
        self._last_write = now
        if addr == self.data_addr:
            self._write_data(value)
        elif addr == self.control_addr:
            self._write_control(value)
        else:
            raise KeyError(f"{self.name}: 0x{addr:06X} is not one of its registers")

    def status(self) -> int:
        st = self._st
        if self.config.dsr_asserted:
            st |= ST_DSR
        return st

    # -- control --------------------------------------------------------------------------------
    def _write_control(self, v: int) -> None:
        if self._expect == "mode":
            self._write_mode(v)
        elif self._expect == "sync1":
            self._expect = "sync2" if self._sync_count == 2 else "command"
        elif self._expect == "sync2":
            self._expect = "command"
        else:
            self._write_command(v)

    def _write_mode(self, v: int) -> None:
        factor_bits = v & 0x03
        self._data_bits = 5 + ((v >> 2) & 0x03)
        self._parity = ("even" if v & 0x20 else "odd") if v & 0x10 else "none"
        if factor_bits == 0:                  # synchronous: 1 (bit 7 = 1) or 2 sync characters
            self._sync_mode = True
            self._factor = None
            self._sync_count = 1 if v & 0x80 else 2
            self._expect = "sync1"
            return
        self._sync_mode = False
        self._factor = BAUD_FACTORS[factor_bits]
        stop = STOP_BITS.get(v >> 6)
        if stop is None:
            self.ctx.violation(self.name, messages.usart_mode_stop(v))
            stop = 1
        self._stop_bits = stop
        self._expect = "command"
        self._configure_receiver()
        self._check_txc()

    def _write_command(self, v: int) -> None:
        if v & CMD_IR:
            if self.config.internal_reset_full:
                self._reset()
            else:
                self._expect = "mode"
            return
        if self._sync_mode and v & (CMD_TXEN | CMD_RXE) and not self._sync_reported:
            self._sync_reported = True
            self.ctx.violation(self.name, messages.usart_sync())
        old = self._cmd
        self._cmd = v
        now = self._now()
        if v & CMD_ER:
            self._st &= ~(ST_PE | ST_OE | ST_FE)
        if (v ^ old) & CMD_SBRK:
            self.tx_line.set_break_at(now, bool(v & CMD_SBRK))
        if (v ^ old) & CMD_RXE:
            if v & CMD_RXE and self._factor is not None:
                self._configure_receiver()
                self.receiver.enable(now)
            elif not v & CMD_RXE:
                self.receiver.disable()
        if v & CMD_TXEN:
            self._try_start()
        self._update_pins()

    # -- transmitter ----------------------------------------------------------------------------
    def _write_data(self, v: int) -> None:
        if self._holding is not None:
            self.ctx.violation(self.name, messages.usart_data_while_full(v, self._holding))
            self._holding = v
            if self._hold_plan is not None:   # already planned on the wire: re-plan it
                start, end, ev_transfer, ev_end = self._hold_plan
                self.sched.cancel(ev_transfer)
                self.sched.cancel(ev_end)
                self._hold_plan = None
                self._tx_busy_until = start
                self._plan_character(start)
            return
        self._holding = v
        self._st &= ~ST_TXRDY
        if self._cmd & CMD_TXEN:              # "resets upon receiving a character from the CPU"
            self._st &= ~ST_TXEMPTY
        self._try_start()
        self._update_pins()

    def _try_start(self) -> None:
        if (self._holding is None or self._hold_plan is not None or self._factor is None
                or not self._cmd & CMD_TXEN or not self.config.cts_asserted):
            return
        start = max(self.baud.next_edge_at(self._now()), self._tx_busy_until)
        self._plan_character(start)

    def _plan_character(self, start: int) -> None:
        cell = self._factor * self.baud.period_ticks
        end = self.tx_line.drive_frame_at(
            start, frame_shape(self._holding, self._data_bits, self._parity), cell,
            stop_length(cell, self._stop_bits))
        ev_transfer = self.sched.at(self._cycle(start), self._on_transfer)
        ev_end = self.sched.at(self._cycle(end), self._on_char_sent, end)
        events = self._tx_events
        if len(events) >= TX_EVENTS_KEPT:
            # (those that fired or were cancelled go, now and then: a character's are two)
            now = self.sched.now
            events = self._tx_events = [e for e in events if not e.cancelled and e.cycle >= now]
        events.append(ev_transfer)
        events.append(ev_end)
        self._hold_plan = (start, end, ev_transfer, ev_end)
        self._tx_busy_until = end
        self._check_txc()

    def _on_transfer(self) -> None:
        """Holding register -> shift register: the start bit begins."""
        self._holding = None
        self._hold_plan = None
        self._st |= ST_TXRDY
        self._st &= ~ST_TXEMPTY
        self._update_pins()

    def _on_char_sent(self, end: int) -> None:
        """The last stop bit of a character ended."""
        if self._tx_busy_until == end and self._hold_plan is None:
            self._st |= ST_TXEMPTY
            self._update_pins()

    # -- receiver -------------------------------------------------------------------------------
    def _configure_receiver(self) -> None:
        if self._factor is None:
            return
        self.receiver.configure(self.baud.period_ticks, self.baud.origin_ticks, self._factor,
                                self._data_bits, self._parity)

    def baud_changed(self) -> None:
        """The BAUD port was written: new TxC/RxC from now on (a character on the wire keeps the
        timing it started with)."""
        self._configure_receiver()
        self._check_txc()

    def _on_rx_char(self, ch: ReceivedChar) -> None:
        if self._st & ST_RXRDY:
            self._st |= ST_OE
            self.ctx.violation(self.name, messages.usart_overrun(ch.value, self._rx_buf))
        self._rx_buf = ch.value
        self._st |= ST_RXRDY
        if ch.parity_error:
            self._st |= ST_PE
        if ch.framing_error:
            self._st |= ST_FE
        if ch.all_space:
            if self._prev_all_space:
                self._st |= ST_SYNDET       # break detect: low through two frames
            self._prev_all_space = True
        else:
            self._prev_all_space = False
        self._update_pins()

    def _on_rx_mark(self) -> None:
        self._prev_all_space = False
        if self._st & ST_SYNDET:
            self._st &= ~ST_SYNDET
            self._update_pins()

    def _check_txc(self) -> None:
        if self._factor is None:
            return
        state = (self.baud.divisor, self._factor)   # the divisor fixes TxC (one oscillator)
        if state == self._txc_checked:             # checked already: nothing new to report
            return
        self._txc_checked = state
        limit = {1: self.config.txc_max_hz_x1, 16: self.config.txc_max_hz_x16,
                 64: self.config.txc_max_hz_x64}[self._factor]
        if self.baud.txc_above(limit) and state != self._txc_reported:
            self._txc_reported = state
            self.ctx.violation(self.name, messages.usart_txc(self.baud.txc_khz(), limit,
                                                            self._factor))

    # -- output pins ----------------------------------------------------------------------------
    def _levels(self) -> tuple[bool, bool, bool, bool]:
        """The output pins in LINES order: TxRDY pin = TxRDY status x TxEN x CTS (data sheet);
        RxRDY masked while RxE = 0 (as MAME); TxEMPTY; SYNDET/BRKDET."""
        st, cmd = self._st, self._cmd
        return (bool(st & ST_TXRDY and cmd & CMD_TXEN and self.config.cts_asserted),
                bool(st & ST_RXRDY and cmd & CMD_RXE), bool(st & ST_TXEMPTY),
                bool(st & ST_SYNDET))

    def pin(self, line: str) -> bool:
        if line not in self.LINES:
            raise KeyError(f"{self.name} has no line {line!r}")
        return self._levels()[self.LINES.index(line)]

    def signal(self, line: str):
        """A callable giving the current level of an output pin (for the status port): the level
        _update_pins last drove, which runs after every change of the status or the command (so
        it is pin(line), without working the levels out again at each status-port read)."""
        self.pin(line)
        k = self.LINES.index(line)
        return lambda: self._pins[k]

    def _update_pins(self) -> None:
        """Drive every output line whose level changed (in LINES order); pin() says each level."""
        levels = self._levels()
        old = self._pins
        if levels == old:
            return
        self._pins = levels
        set_line = self.ctx.set_line
        for name, was, level in zip(self._line_names, old or self._UNDRIVEN, levels):
            if was is not level:
                set_line(name, level)
