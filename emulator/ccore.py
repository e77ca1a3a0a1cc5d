"""The compiled core (C sources in emulator/_ccore, built as the extension emulator._c31) behind
the Python CPU's interface.

    cpu = CCPU(bus, sched)           # like emulator.cpu.CPU(bus, sched); the bus's memory moves
                                     # into the compiled machine (Bus.backend)

What runs in C: registers, the instruction handlers (generated from the instruction table by
emulator/cgen.py), the 40-bit float unit, memory, the timing model, the timers, DMA and bus
control, the event queue, and decoding (emulator/_ccore/decode.c turns each new instruction word
into the handler id and operands, once per address, from tables generated out of the instruction
table; the Python Predecoder below is the reference it is tested against and the callback used
when it is turned off).  What stays in Python: configuration (every
setting is read from the Python modules that define it, so one source of truth), the messages of
violations and warnings (C reports codes and numbers), and observers (a run with observers steps
the compiled machine one instruction at a time and replays its access log).

`extension()` returns the module or None; `unavailable_reason()` says why (not built, or built
from another instruction table: the module carries emulator.cgen.table_hash()).
"""
from __future__ import annotations

from . import cgen, csource, fpu, isa, onchip, timing as _timing
from . import cpu as _cpu
from .asm.operands import Direct, Imm, Indirect, Reg
from .cabi import (LG_IDLE, LG_INTERRUPT, OPF_COND_FLUSH, OPF_FLUSH, OPF_FORBIDDEN_IN_SLOT,
                   OPF_IDLE, OPF_ILLEGAL, OPF_NOP, RK_DEVICE, RK_ONCHIP, RK_PLAIN, RP_DEVICE,
                   RP_INTERLOCK, RP_ROM_WRITE, RP_SERIAL, RP_SLOT, RP_UNMAPPED)
from .bus import ADDRESS_MASK, PERIPH_END, PERIPH_START, RAM0_END, RAM0_START, RAM1_END, \
    RAM1_START, BusError
from .decode import ShortFloat, Target, decode
from .sched import Scheduler

_EXT = None
_WHY = None
_LOADED = False

#: the IDLE word that ends a tick (the budget meter's definition, frontend.budget.IDLE_WORD)
IDLE_WORD = next(f.bits for f in isa.FORMS if f.name == "idle")


def extension():
    """The compiled module, or None (then unavailable_reason() says why)."""
    global _EXT, _WHY, _LOADED
    if _LOADED:
        return _EXT
    _LOADED = True
    try:
        from . import _c31
    except ImportError as e:
        _WHY = f"the compiled core is not built ({e})"
        return None
    if _c31.TABLE_HASH != cgen.table_hash():
        _WHY = ("the compiled core was built from another instruction table "
                f"({_c31.TABLE_HASH} != {cgen.table_hash()}): rebuild it (make, or pip install "
                f"-e .)")
        return None
    if csource.DIRECTORY.is_dir():          # sources beside it (a checkout): the same ones?
        built, now = getattr(_c31, "SOURCE_HASH", None), csource.source_hash()
        if built != now:
            _WHY = (f"the compiled core is older than emulator/_ccore (built from {built}, the "
                    f"sources are {now}): rebuild it (make, or pip install -e .)")
            return None
    _c31.set_layout(_layout())
    _EXT = _c31
    return _EXT


def unavailable_reason() -> str | None:
    extension()
    return _WHY


def _layout() -> dict:
    o = onchip
    return dict(
        dma_control=o.DMA_CONTROL, dma_source=o.DMA_SOURCE, dma_dest=o.DMA_DEST,
        dma_count=o.DMA_COUNT, timer_base=tuple(o.TIMER_BASES), timer_gcr=o.TIMER_GCR,
        timer_counter=o.TIMER_COUNTER, timer_period=o.TIMER_PERIOD,
        serial_global=o.SERIAL_GLOBAL, serial_regs=tuple(o.SERIAL_REGS), serial_tx=o.SERIAL_TX,
        bus_control=o.BUS_CONTROL, t_func=o.T_FUNC, t_io=o.T_IO, t_datout=o.T_DATOUT,
        t_datin=o.T_DATIN, t_go=o.T_GO, t_hld=o.T_HLD, t_cp=o.T_CP, t_clksrc=o.T_CLKSRC,
        t_inv=o.T_INV, t_tstat=o.T_TSTAT, t_writable=o.T_WRITABLE,
        timer_cycles_per_count=o.TIMER_CYCLES_PER_COUNT, timer_first_count=o.TIMER_FIRST_COUNT,
        bus_control_reset=o.BUS_CONTROL_RESET, bus_control_writable=o.BUS_CONTROL_WRITABLE,
        s_xreset=o.S_XRESET, s_rreset=o.S_RRESET, tint_bits=tuple(o.TINT_BITS),
        dma_start_mask=o.DMA_START_MASK, dma_abort=o.DMA_ABORT, dma_hold_rw=o.DMA_HOLD_RW,
        dma_hold_xfer=o.DMA_HOLD_XFER, dma_run=o.DMA_RUN, dma_stat_shift=o.DMA_STAT_SHIFT,
        stat_held=o.STAT_HELD, stat_held_mid=o.STAT_HELD_MID, stat_busy=o.STAT_BUSY,
        dma_incsrc=o.DMA_INCSRC, dma_decsrc=o.DMA_DECSRC, dma_incdst=o.DMA_INCDST,
        dma_decdst=o.DMA_DECDST, dma_sync_shift=o.DMA_SYNC_SHIFT, sync_src=o.SYNC_SRC,
        sync_dst=o.SYNC_DST, dma_tc=o.DMA_TC, dma_tcint=o.DMA_TCINT,
        dma_writable=o.DMA_WRITABLE, dint_bit=o.DINT_BIT, dma_ie_shift=o.DMA_IE_SHIFT)


def _config(mode: str, unmapped: str) -> dict:
    """The Python modules' settings, read now (so a test that changes one sees it in both
    cores); the ones the compiled core cannot follow are refused here."""
    c = _cpu
    if c.AR_MODIFY_BITS != 24:
        raise ValueError("the compiled core implements AR_MODIFY_BITS = 24 only")
    if c.PAR_LOAD_ORDER != "second-wins":
        raise ValueError("the compiled core implements PAR_LOAD_ORDER 'second-wins' only")
    if c.INT_PIN_MODE not in ("level", "edge"):
        raise ValueError(f"INT_PIN_MODE {c.INT_PIN_MODE!r}")
    return dict(
        ovm_all_destinations=int(c.OVM_ALL_DESTINATIONS),
        int_overflow_z_exact=int(isa.INT_OVERFLOW_Z == "exact"),
        int_ovm_carry_clear=int(isa.INT_OVM_CARRY == "clear"),
        par_mpy_nz_add=int(c.PAR_MPY_NZ == "add"),
        int_pin_level=int(c.INT_PIN_MODE == "level"),
        int_ack_delay_cycles=c.INT_ACK_DELAY_CYCLES, int_min_low_cycles=c.INT_MIN_LOW_CYCLES,
        lopower_factor=c.LOPOWER_FACTOR, halt_on_idle_without_ie=int(c.HALT_ON_IDLE_WITHOUT_IE),
        swi_halts=int(c.SWI_HALTS), interrupt_entry_cycles=_timing.INTERRUPT_ENTRY_CYCLES,
        microprocessor=int(mode == "microprocessor"),
        unmapped=("error", "warn", "ignore").index(unmapped),
        dma_sync_clears_if=int(onchip.DMA_SYNC_CLEARS_IF),
        underflow_exact=int(fpu.UNDERFLOW_FLAGS == "exact"))


def _timing_dict(settings: _timing.TimingSettings) -> dict:
    s = settings
    return dict(untaken_branch_flushes=int(s.untaken_branch_flushes),
                posted_write_tail=int(s.posted_write_tail), sww_active_low=int(s.sww_active_low),
                cache_modelled=int(s.cache_modelled), freeze_lru=int(s.freeze_lru),
                peripheral_accesses_per_cycle=int(s.peripheral_accesses_per_cycle),
                dbcond_ar_in_decode=int(s.dbcond_ar_in_decode),
                interrupt_entry_cycles=int(s.interrupt_entry_cycles),
                idle_wakeup_cycles=int(s.idle_wakeup_cycles))


# --------------------------------------------------------------------------------------------------
# the predecoder: one Decoded -> the tuple the C Op is filled from
# --------------------------------------------------------------------------------------------------
_FORM_INDEX = {id(f): i for i, f in enumerate(isa.FORMS)}
_HANDLERS = cgen.handler_table()
_ILLEGAL_HANDLER = len(_HANDLERS) + 1
_NO_OPND = (0, 0, 0, 0, 0, 0)


def _opnd(op) -> tuple:
    if isinstance(op, Reg):
        return (isa.REG_NUM[op.name], 0, 0, 0, 0, 0)
    if isinstance(op, Indirect):
        kind, dk = isa.INDIRECT_MODES[op.mode]
        return (0, op.mode, op.ar, op.disp if dk == "d" else 0, 0, 0)
    if isinstance(op, Direct):
        return (0, 0, 0, 0, op.address & 0xFFFF, 0)
    if isinstance(op, ShortFloat):
        return (0, 0, 0, 0, op.bits, fpu.short_to_ext(op.bits))
    if isinstance(op, Imm):
        v = int(op.value)
        return (0, 0, 0, 0, v & 0xFFFFFFFF, fpu.short_to_ext(v & 0xFFFF))
    if isinstance(op, Target):
        return (0, 0, 0, 0, op.address, 0)
    raise AssertionError(op)


#: the predecoder's answers, kept for the process: a pure function of (pc, word, setting), so a
#: second machine (the next run of a batch, a --bench run, a debugger's replay) does not decode
#: the firmware again; at most this many (then started afresh; our choice: a few MB).  A word
#: whose form has no PC-relative field (emulator.decode: only a "rel16" field reads the address)
#: decodes the same at every address, so its answer is kept once under (word, setting): the
#: firmware's 1,226 first-run addresses hold 721 words
PREDECODED_KEPT = 1 << 16
_PREDECODED: dict = {}
_PC_RELATIVE_FORMS = frozenset(id(f) for f in isa.FORMS
                               if any(fl.kind == "rel16" for fl in f.fields))


class Predecoder:
    """Called by the machine with (pc, word) for each instruction word it meets the first time
    at an address; returns (handler, cycles, cond, flags, uses, writes, timing base, operands).
    `dbcond_ar_in_decode` follows the timing model's setting (emulator.timing.instr_timing)."""

    def __init__(self, dbcond_ar_in_decode: bool = True):
        self.dbcond_ar_in_decode = dbcond_ar_in_decode
        self.count = 0

    def __call__(self, pc: int, word: int):
        self.count += 1
        setting = self.dbcond_ar_in_decode
        got = _PREDECODED.get((word, setting))
        if got is None:
            key = (pc, word, setting)
            got = _PREDECODED.get(key)
            if got is None:
                if len(_PREDECODED) >= PREDECODED_KEPT:
                    _PREDECODED.clear()
                d = decode(word, pc)
                if d.form is None or id(d.form) not in _PC_RELATIVE_FORMS:
                    key = (word, setting)
                got = _PREDECODED[key] = self._answer(d, word)
        return got

    def _predecode(self, pc: int, word: int):
        """The answer for `word` at `pc`, computed afresh (no cache)."""
        return self._answer(decode(word, pc), word)

    def _answer(self, d, word: int):
        f = d.form
        if f is None:
            return (_ILLEGAL_HANDLER, 1, 0, OPF_ILLEGAL, 0, 0, 1, ())
        index, forbidden, nop, fields = _form_static(f)
        ops = d.ops                         # in the form's field order
        modes = tuple(_MODE_OF_TYPE.get(type(op), "imm") if fixed is None else fixed
                      for op, fixed in zip(ops, fields))
        h = _HANDLERS[(index, modes)]
        it = _timing.instr_timing(d, self.dbcond_ar_in_decode)
        flags = forbidden | (OPF_FLUSH if it.flush else 0) | \
            (OPF_IDLE if word == IDLE_WORD else 0) | \
            (OPF_COND_FLUSH if it.flush and d.cond > 0 else 0) | \
            (OPF_NOP if nop and not isinstance(d.raw.get("src"), Indirect) else 0)
        return (h, f.cycles, max(d.cond, 0), flags, it.uses, it.writes, it.base,
                tuple(map(_opnd, ops)))


#: per form, what the predecoder's answer takes from the form alone: (its index, the
#: forbidden-in-a-delay-slot flag, "is the NOP", per field its handler mode when the field has
#: one (cgen._field_modes) or None when the operand decides: a general or 3-operand field's
#: register, direct, indirect or else immediate operand, _MODE_OF_TYPE)
_FORM_STATIC: dict = {}
_MODE_OF_TYPE = {Reg: "reg", Direct: "dir", Indirect: "ind"}


def _form_static(f: isa.Form) -> tuple:
    got = _FORM_STATIC.get(id(f))
    if got is None:
        got = _FORM_STATIC[id(f)] = (
            _FORM_INDEX[id(f)], OPF_FORBIDDEN_IN_SLOT if f.sem in _cpu.FORBIDDEN_IN_SLOT else 0,
            f.sem == "nop",
            tuple(None if fl.kind in ("g", "t3") else cgen._field_modes(fl)[0] for fl in f.fields))
    return got


# --------------------------------------------------------------------------------------------------
# views the rest of the emulator reads (CPU.timing, CPU.periph, CPU.r)
# --------------------------------------------------------------------------------------------------
class CTiming:
    """cpu.timing of the compiled core: its settings and the model's totals."""

    def __init__(self, cpu: "CCPU", settings: _timing.TimingSettings):
        self._cpu = cpu
        self.settings = settings
        self.last_notes: tuple = ()

    @property
    def totals(self) -> dict:
        t = self._cpu.m.timing_totals()
        out = dict(zip(_timing.CAUSES, t[:5]))
        if t[5]:
            out[_timing.DMA_CAUSE] = t[5]
        return out

    @property
    def instructions(self) -> int:
        return self._cpu.m.timing_state()["instructions"]

    def state(self) -> dict:
        return self._cpu.m.timing_state()


class _DmaView:
    def __init__(self, cpu):
        self._cpu = cpu

    @property
    def transfers(self) -> int:
        return self._cpu.m.onchip_state()["dma"][4]


class _TimerView:
    def __init__(self, cpu, n):
        self._cpu = cpu
        self._n = n

    @property
    def _s(self):
        return self._cpu.m.onchip_state()[f"timer{self._n}"]

    gcr = property(lambda self: self._s[0])
    period = property(lambda self: self._s[1])
    c0 = property(lambda self: self._s[2])
    t0 = property(lambda self: self._s[3])
    running = property(lambda self: bool(self._s[4]))


class COnChip:
    """cpu.periph of the compiled core: the peripheral-bus registers through the bus."""
    name = "peripheral bus"

    def __init__(self, cpu: "CCPU"):
        self._cpu = cpu
        self.dma = _DmaView(cpu)
        self.timers = (_TimerView(cpu, 0), _TimerView(cpu, 1))

    def read(self, a: int) -> int:
        return self._cpu.m.read(a)

    def peek(self, a: int) -> int:
        return self._cpu.m.peek(a)

    def write(self, a: int, v: int) -> None:
        self._cpu.m.write(a, v & 0xFFFFFFFF)
        self._cpu._drain()

    @property
    def bus_control(self) -> int:
        return self._cpu.m.onchip_state()["bus_control"]

    @property
    def sww(self) -> int:
        return (self.bus_control >> onchip.SWW_SHIFT) & onchip.SWW_MASK

    @property
    def wtcnt(self) -> int:
        return (self.bus_control >> onchip.WTCNT_SHIFT) & onchip.WTCNT_MASK


class RegisterFile:
    """cpu.r of the compiled core: reads and writes go to the machine."""

    def __init__(self, m):
        self._m = m

    def __getitem__(self, n):
        if isinstance(n, slice):
            return self._m.regs()[n]
        return self._m.regs()[n]

    def __setitem__(self, n, v):
        self._m.set_reg(n, v & ((1 << 40) - 1 if n < 8 else 0xFFFFFFFF))

    def __len__(self):
        return isa.NUM_REGS

    def __iter__(self):
        return iter(self._m.regs())

    def __eq__(self, other):
        try:
            return list(self) == list(other)
        except TypeError:                   # not a sequence of registers
            return NotImplemented


class CEvent:
    """An event of CScheduler (emulator.sched.Event's fields)."""
    __slots__ = ("handle", "cycle", "key", "cancelled")

    def __init__(self, handle, cycle, key):
        self.handle = handle
        self.cycle = cycle
        self.key = key
        self.cancelled = False


class CScheduler(Scheduler):
    """emulator.sched.Scheduler's interface on the compiled machine's event queue: Python
    callbacks are events of the machine (kind EV_PYTHON), ordered with its own events by cycle
    and then by the order they were scheduled, exactly as in the Python scheduler."""

    def __init__(self, clock_hz: float, machine):
        self.clock_hz = float(clock_hz)
        self._m = machine
        self._pending: dict[int, tuple] = {}
        self._key = 0
        self.on_earlier = None
        machine.set_event_callback(self._fire)

    @property
    def now(self) -> int:
        return self._m.now

    @now.setter
    def now(self, v: int) -> None:
        self._m.set_now(int(v))

    def _fire(self, key: int) -> None:
        cb, args = self._pending.pop(key)
        cb(*args)

    def at(self, cycle: int, callback, *args) -> CEvent:
        self._key += 1
        self._pending[self._key] = (callback, args)
        handle, at = self._m.schedule(int(cycle), self._key)
        return CEvent(handle, at, self._key)

    def after(self, cycles: int, callback, *args) -> CEvent:
        return self.at(self.now + int(cycles), callback, *args)

    def cancel(self, ev) -> None:
        if ev is not None:
            ev.cancelled = True
            self._m.cancel(ev.handle)
            self._pending.pop(ev.key, None)

    def next_cycle(self) -> int:
        return self._m.next_event()

    def run_due(self, cycle: int) -> None:
        self._m.run_due(int(cycle))


# --------------------------------------------------------------------------------------------------
# the CPU
# --------------------------------------------------------------------------------------------------
class CCPU:
    """emulator.cpu.CPU's interface on the compiled machine (see the module docstring)."""
    #: not machine state (emulator/snapshot.py): the debugger's breakpoints and observers
    _SNAPSHOT_SKIP = ("breakpoints", "_observers")

    core = "c"

    def __init__(self, bus, sched, mode: str = "microprocessor", onchip: bool = True):
        ext = extension()
        if ext is None:
            raise RuntimeError(_WHY)
        if mode not in _cpu.MODES:
            raise ValueError(f"mode must be one of {_cpu.MODES}, not {mode!r}")
        self.bus = bus
        self.sched = sched
        self.mode = mode
        self._timing = None
        self._pre = Predecoder(_timing.TimingSettings().dbcond_ar_in_decode)
        self.m = ext.Machine(float(sched.clock_hz), _config(mode, bus.unmapped), self._pre,
                             bool(onchip))
        # new addresses are decoded in C (emulator/_ccore/decode.c, the same answers as
        # self._pre's: tests/emulator/test_ccore_cdecode.py); self._pre stays the machine's
        # callback for when that is turned off (set_flag "c_predecode" 0)
        self.m.set_flag("c_predecode_dbcond", int(self._pre.dbcond_ar_in_decode))
        self.m.set_flag("c_predecode", 1)
        # the machine's own event queue serves Python callbacks too (a Python Scheduler handed
        # in must have nothing scheduled yet)
        if getattr(sched, "_heap", None):
            raise ValueError("the scheduler already has events; give the compiled core a new one")
        self.sched = CScheduler(sched.clock_hz, self.m)
        self.r = RegisterFile(self.m)
        self.violations: list[str] = []
        self.on_violation = None
        #: on_violation_at(what, cycle, pc), on_device_report(kind, cycle, pc, a, b, c, x, y, z):
        #: the board's, when it wants the cycle and PC each report was made at
        self.on_violation_at = None
        self.on_device_report = None
        self.on_xf = None
        self.last_halt = None
        self.halt_request = None          # (reason, detail): request_stop's, taken at the next report hand-over
        self.last_causes = None
        self.halt_pending = None
        self.breakpoints = _Breakpoints(self.m)
        self._observers = []
        self._regions: list = []
        for r in bus.regions:
            self.map_region(r)
        bus.backend = self
        bus.pc_source = lambda: self.m.state()["pc_cur"]
        self.periph = None
        if onchip:
            self.periph = COnChip(self)
            bus.map(PERIPH_START, PERIPH_END, self.periph, "peripheral bus", external=False)
            bus.map(RAM0_START, RAM0_END, None, "internal RAM0", external=False)
            bus.map(RAM1_START, RAM1_END, None, "internal RAM1", external=False)

    # -- memory (Bus.backend) ------------------------------------------------------------------
    def map_region(self, r) -> None:
        if r.device is None:
            kind, dev = RK_PLAIN, -1
        elif isinstance(r.device, COnChip):
            kind, dev = RK_ONCHIP, -1
        elif hasattr(r.device, "c_reg"):          # a compiled board device (peripherals/cboard)
            kind, dev = RK_DEVICE, r.device.c_reg
        else:
            raise NotImplementedError(f"region {r.name}: the compiled core has no device "
                                      f"{type(r.device).__name__} (use the Python core)")
        self._regions.append(r)
        self.m.map(r.start, r.end, kind, int(r.writable), int(r.external), int(r.wait_states),
                   dev, len(self._regions) - 1, int(r.lazy))

    def peek(self, a: int) -> int:
        return self.m.peek(a)

    def poke(self, a: int, v: int) -> None:
        self.m.poke(a, v)

    def bus_read(self, a: int) -> int:
        try:
            v = self.m.read(a)
        except RuntimeError as e:
            raise BusError(str(e), address=a) from None
        self._drain()
        return v

    def bus_write(self, a: int, v: int) -> None:
        try:
            self.m.write(a, v)
        except RuntimeError as e:
            raise BusError(str(e), address=a) from None
        self._drain()

    # -- registers and state -------------------------------------------------------------------
    @property
    def pc(self) -> int:
        return self.m.pc

    @pc.setter
    def pc(self, v: int) -> None:
        self.m.pc = v

    @property
    def cycles(self) -> int:
        return self.m.cycles

    @cycles.setter
    def cycles(self, v: int) -> None:
        self.m.cycles = v

    @property
    def instructions(self) -> int:
        return self.m.instructions

    @property
    def idle(self) -> bool:
        return bool(self.m.state()["idle"])

    @property
    def lowpower(self) -> bool:
        return bool(self.m.state()["lowpower"])

    @property
    def pins(self) -> int:
        return self.m.state()["pins"]

    @property
    def pc_of_current_instruction(self) -> int:
        return self.m.state()["pc_cur"]

    def reg(self, name: str) -> int:
        return self.pc if name.lower() == "pc" else self.m.regs()[isa.REG_NUM[name.lower()]]

    def set_reg(self, name: str, value: int) -> None:
        if name.lower() == "pc":
            self.m.pc = value & ADDRESS_MASK
        else:
            n = isa.REG_NUM[name.lower()]
            self.m.set_reg(n, value & ((1 << 40) - 1 if n < 8 else 0xFFFFFFFF))

    def set_pin(self, n: int, level: int) -> None:
        self.m.set_pin(n, 1 if level else 0)

    def request_interrupt(self, bit: int) -> None:
        self.m.request_interrupt(bit)

    def set_xf_input(self, n: int, level: int) -> None:
        self.m.set_flag(f"xf_in{n}", 1 if level else 0)

    def xf_output(self, n: int):
        iof = self.m.regs()[isa.REG_IOF]
        if not iof & _cpu.IOF_IO[n]:
            return None
        return 1 if iof & _cpu.IOF_OUT[n] else 0

    # -- the timing model ----------------------------------------------------------------------
    @property
    def timing(self):
        return self._timing

    @timing.setter
    def timing(self, model) -> None:
        if model is None:
            self.m.set_timing(None)
            self._timing = None
            return
        settings = model.settings if hasattr(model, "settings") else model
        self._pre.dbcond_ar_in_decode = settings.dbcond_ar_in_decode
        self.m.set_flag("c_predecode_dbcond", int(settings.dbcond_ar_in_decode))
        self._timing = CTiming(self, settings)
        self.m.set_timing(_timing_dict(settings))

    # -- running -------------------------------------------------------------------------------
    def reset(self) -> None:
        try:
            self.m.reset()
        except RuntimeError as e:
            raise BusError(str(e)) from None
        self._drain()

    def _halted(self, res):
        if res is None:
            return None
        reason, detail = res
        pc = self.m.pc
        word = self.m.peek(pc)
        if reason == "illegal":
            detail = f"0x{word:08x} at 0x{pc:06x}: {decode(word, pc).illegal}"
        self.last_halt = (reason, detail, pc, word)
        return reason

    def run(self, max_cycles: int | None = None):
        if self._observers:
            return self._run_observed(max_cycles)
        end = None if max_cycles is None else self.m.cycles + max_cycles
        while True:
            res = self.m.run(-1 if end is None else max(0, end - self.m.cycles))
            self._drain()
            if res is not None and res[0] == "reports":     # C's reports were full: handed over
                if self.halt_request is not None:
                    return self._stop_requested()
                continue
            if self.halt_request is not None and res is None:
                return self._stop_requested()
            return self._halted(res)

    def request_stop(self, reason: str, detail: str = "") -> None:
        """Stop the run at the next instruction boundary the reports reach Python at (a
        violation handler asks for it); run() returns `reason`."""
        self.halt_request = (reason, detail)

    def _stop_requested(self):
        reason, detail = self.halt_request
        self.halt_request = None
        pc = self.m.pc
        self.last_halt = (reason, detail, pc, self.m.peek(pc))
        return reason

    def step(self):
        res = self.m.step()
        self._drain()
        if self._timing is not None:
            self.last_causes = self._causes()
        return self._halted(res)

    def _run_observed(self, max_cycles):
        end = None if max_cycles is None else self.m.cycles + max_cycles
        self.m.set_flag("logging", 1)
        self.m.set_flag("log_accesses", 1)
        try:
            while True:
                pc = self.m.pc
                before = self.m.cycles
                left = -1 if end is None else max(0, end - before)
                res = self.m.run(left, True)
                self._drain()
                if res is not None and res[0] == "reports":      # before the instruction ran
                    continue
                self._replay(pc, before)
                if res is None:
                    return None
                if res[0] != "stepped":
                    return self._halted(res)
                if self.halt_request is not None:      # an observer asked (a watchpoint)
                    return self._stop_requested()
        finally:
            self.m.set_flag("logging", 0)
            self.m.set_flag("log_accesses", 0)

    def _replay(self, pc, before):
        """Observer events of what the last single run did: accesses, then the instruction or
        the interrupt taken (the order emulator.cpu.CPU gives them)."""
        accesses = self.m.take_accesses()
        log = self.m.take_log()
        taken = [e for e in log if e[0] == LG_INTERRUPT]
        for kind, a, v in accesses:
            region = self.bus.region_at(a)
            for cb in self._observers:
                cb("read" if kind == 0 else "write", a, v, region)
        notes = self._timing is not None and self._timing.settings.notes
        if taken:
            self.last_causes = self._causes()
            if notes:
                self._timing.last_notes = self._notes("SP")
            for e in taken:
                for cb in self._observers:
                    cb("interrupt", e[1], self.m.pc)
            return
        if self.m.instructions:
            word = self.m.peek(pc)
            d = decode(word, pc)
            c = self.m.cycles - before
            self.last_causes = self._causes() if self._timing is not None else None
            if notes:
                self._timing.last_notes = self._notes(
                    _timing.instr_timing(d, self._pre.dbcond_ar_in_decode).use_names)
            for cb in self._observers:
                cb("exec", pc, d, c)

    def _causes(self) -> dict:
        t = self.m.last_causes()
        names = _timing.CAUSES + (_timing.DMA_CAUSE,)
        return {k: v for k, v in zip(names, t[:6]) if v or k == "base"}

    def _notes(self, use_names: str) -> tuple:
        """The timing model's notes of the last instruction, in emulator.timing's wording and
        order (TimingModel._place): cache, register stall, DMA, wait, memory."""
        base, branch, reg, mem, wait, dma, reg_stall, cache = self.m.last_causes()
        notes = []
        if cache == 1:
            notes.append("cache hit")
        elif cache == 2:
            notes.append("cache miss")
        if reg_stall:
            notes.append(f"+{reg_stall} register conflict {use_names}")
        if dma:
            notes.append(f"+{dma} DMA")
        if wait:
            notes.append(f"+{wait} wait")
        if mem:
            notes.append(f"+{mem} memory conflict")
        return tuple(notes)

    # -- the budget meter's record --------------------------------------------------------
    def enable_budget_log(self) -> None:
        self.m.set_flag("logging", 1)
        self.m.set_flag("profiling", 1)

    def take_log(self) -> list:
        return self.m.take_log()

    def take_log_array(self):
        """take_log as an (n, 6) int64 array (emulator.cpu.CPU.take_log_array)."""
        import numpy as np
        return np.frombuffer(self.m.take_log_bytes(), dtype=np.int64).reshape(-1, 6)

    def take_profile(self) -> dict:
        return self.m.take_profile()

    def observe(self, callback) -> None:
        self._observers.append(callback)

    def unobserve(self, callback) -> None:
        self._observers.remove(callback)

    # -- reports -------------------------------------------------------------------------------
    def violation(self, what: str) -> None:
        self.violations.append(f"cycle {self.cycles} PC 0x{self.pc_of_current_instruction:06x}: "
                               f"{what}")
        if self.on_violation:
            self.on_violation(what)

    def _drain(self) -> None:
        for kind, cycle, pc, a, b, c, x, y, z in self.m.reports():
            if kind == RP_SLOT:
                what = f"{decode(a, pc).mnemonic} in a delay slot (not allowed, SPRU031 13)"
            elif kind == RP_INTERLOCK:
                what = (f"interlocked {isa.INTERLOCK_KINDS[a]} waits for XF1 = 0, which "
                        f"never comes")
            elif kind == RP_SERIAL:
                what = "serial port 0 enabled: not connected on this board"
            elif kind == RP_ROM_WRITE:
                r = self._regions[c]
                msg = f"write of 0x{b:08x} to read-only {r.name} at 0x{a:06x} (PC 0x{pc:06x})"
                at = getattr(self.bus, "on_report_at", None)
                if at:
                    at(msg, cycle, pc)
                elif self.bus.on_report:
                    self.bus.on_report(msg)
                else:
                    self.bus.warnings.append(msg)
                continue
            elif kind >= RP_DEVICE:
                self.on_device_report(kind, cycle, pc, a, b, c, x, y, z)
                continue
            elif kind == RP_UNMAPPED:
                msg = f"unmapped {'write' if b else 'read'} at 0x{a:06x} (PC 0x{pc:06x})"
                self.bus.warnings.append(msg)
                if self.bus.on_report:
                    self.bus.on_report(msg)
                continue
            else:
                raise AssertionError(kind)
            self.violations.append(f"cycle {cycle} PC 0x{pc:06x}: {what}")
            if self.on_violation_at:
                self.on_violation_at(what, cycle, pc)
            elif self.on_violation:
                self.on_violation(what)


class _Breakpoints(set):
    """cpu.breakpoints of the compiled core: a set that keeps the machine's bitmap in step."""

    def __init__(self, m):
        super().__init__()
        self._m = m

    def add(self, a):
        super().add(a)
        self._m.set_breakpoint(a, True)

    def discard(self, a):
        super().discard(a)
        self._m.set_breakpoint(a, False)

    def remove(self, a):
        super().remove(a)
        self._m.set_breakpoint(a, False)

    def clear(self):
        for a in list(self):
            self._m.set_breakpoint(a, False)
        super().clear()
