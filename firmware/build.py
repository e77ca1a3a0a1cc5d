"""Build the IMU firmware: `python -m firmware build [-o PATH] [--board FILE] [--force]
[--estimator paper|enhanced]`.

    from firmware.build import build
    image_path = build()              # firmware/build/imu.out, rebuilt only when a source is newer

What it does:
1. Reads the board file (default: the paper's board, peripherals/boards/imu1996.toml) and writes
   `build/board.inc`: the board's facts the firmware needs, as `.set` lines (CLKIN, device register
   offsets from the I/O base, status-port bit masks, multiplexer input numbers, interrupt enable
   masks, the largest region wait states, the 8251A write recovery and the multiplexer settling
   time in instruction cycles).  The firmware derives everything else from them (the timer 0
   period from CLKIN, the BAUD divisor from the oscillator).  One source of truth: the board file.
2. Assembles `firmware/imu.asm` (which includes constants.asm, math.asm and board.inc) with the
   project's assembler, sections placed per the board's Table 3 map:
       vectors  0x000000 (the board's "vectors" EPROM)
       .text    0x000040 (start of the "rom" EPROM), .const right after it
       .bss     internal RAM block 0 (0x809800; the stack is in block 1, set up by the firmware)
   The roll/pitch estimator is chosen at build time: the assembler define ESTIMATOR (0 the
   paper's Table 4, the default: the image is the one without the option, byte for byte; 1 the
   enhanced estimator of firmware/enhanced.asm, image `build/imu-enhanced.out`).  A define, not
   a `.set` in a generated file, so the paper's image carries no new symbol.
3. Writes `build/imu.out` (TI COFF), `build/imu.lst` (listing), `build/imu.map` and
   `build/imu.board` (the board file it was built for: another board also triggers a rebuild).

Errors (a bad board file, an assembly error, a board the firmware cannot drive) raise BuildError
with a message naming the file; the command line prints it and exits with status EXIT_ERROR
(2, as `python -m emulator run` does for a bad input); so does an output path it cannot write
(a directory, a read-only directory), with a message naming the path.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path

from firmware.constants import DEFAULT_ESTIMATOR, ESTIMATORS

FIRMWARE_DIR = Path(__file__).resolve().parent
BUILD_DIR = FIRMWARE_DIR / "build"
MAIN_SOURCE = FIRMWARE_DIR / "imu.asm"
#: every file the image depends on (besides the board file): a newer one triggers a rebuild
SOURCES = (MAIN_SOURCE, FIRMWARE_DIR / "constants.asm", FIRMWARE_DIR / "math.asm",
           FIRMWARE_DIR / "enhanced.asm", Path(__file__).resolve())
IMAGE_NAME = "imu.out"
#: the image of each estimator in BUILD_DIR
IMAGE_NAMES = {"paper": IMAGE_NAME, "enhanced": "imu-enhanced.out"}
BOARD_INC = "board.inc"

#: Table 3 / the board file's memory names where the sections go
VECTORS_MEMORY, CODE_MEMORY = "vectors", "rom"
VARS_MEMORY, STACK_MEMORY = "ram0", "ram1"

#: the interrupt wiring the firmware's vector table is written for (imu.asm: INT0 UART 1
#: receive, INT1 UART 1 transmit, INT2 UART 2 receive, INT3 unused); a board wired otherwise is
#: refused rather than silently mis-driven
EXPECTED_INTERRUPTS = {"INT0": "uart1.rxrdy", "INT1": "uart1.txrdy", "INT2": "uart2.rxrdy"}
#: the device names and roles the firmware talks to
IO_REGISTERS = (("uart1", "data"), ("uart1", "control"), ("uart2", "data"), ("uart2", "control"),
                ("baud", "divisor"), ("mux", "control"), ("adc", "data"), ("adc", "start"),
                ("status", "status"), ("led", "led"))
STATUS_SIGNALS = ("adc.dav", "adc.otr", "uart1.txrdy")
SENSORS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")
#: the multiplexer settling the firmware waits for: a step over the converter's whole span, to
#: half an LSB (the converter's own criterion, peripherals/ad1671.py), for the slowest source
SETTLE_TOLERANCE_LSB = 0.5
#: extra instruction cycles added to every derived delay (our choice: a margin for rounding)
DELAY_MARGIN_CYCLES = 2
#: exit status of the command line for a build that fails (bad input, unwritable output)
EXIT_ERROR = 2


class BuildError(Exception):
    """The firmware cannot be built (message names the file and the problem)."""


def _spec(board):
    from peripherals.boardspec import BoardSpecError, load_board  # noqa: PLC0415
    try:
        return load_board(board) if board else load_board()
    except BoardSpecError as e:
        raise BuildError(str(e)) from None


def board_include(board=None) -> str:
    """The text of build/board.inc for a board file (default: the paper's board)."""
    from peripherals.ad1671 import RANGES, lsb_volts  # noqa: PLC0415
    from peripherals.adg506 import EN_BIT, Adg506  # noqa: PLC0415
    from peripherals.context import TestContext  # noqa: PLC0415
    spec = _spec(board)
    where = str(spec.path)
    mem = {m.name: m for m in spec.memories}
    for name in (VECTORS_MEMORY, CODE_MEMORY, VARS_MEMORY, STACK_MEMORY):
        if name not in mem:
            raise BuildError(f"{where}: no memory named {name!r} (the firmware's section map "
                             f"needs vectors, rom, ram0, ram1)")
    for pin, line in EXPECTED_INTERRUPTS.items():
        if spec.interrupts.get(pin) != line:
            raise BuildError(f"{where}: [interrupts] {pin} is {spec.interrupts.get(pin)!r}; "
                             f"the firmware's vector table expects {line!r}")
    regs = {}
    for dev, role in IO_REGISTERS:
        d = spec.devices.get(dev)
        if d is None or role not in d.registers:
            raise BuildError(f"{where}: no device register {dev}.{role}")
        regs[(dev, role)] = d.registers[role]
    io_base = min(regs.values()) & ~0xFF
    for (dev, role), a in regs.items():
        if not io_base <= a <= io_base + 0xFF:
            raise BuildError(f"{where}: {dev}.{role} at 0x{a:06X} is not within 255 words of "
                             f"0x{io_base:06X} (the firmware reaches I/O as *+AR7(offset))")
    if io_base & 0xFFFF:
        raise BuildError(f"{where}: I/O base 0x{io_base:06X} is not a multiple of 0x10000")
    status = spec.devices["status"].config
    bits = {sig: n for n, sig in status.bits.items()} if hasattr(status, "bits") else {}
    for sig in STATUS_SIGNALS:
        if sig not in bits:
            raise BuildError(f"{where}: the status port has no bit for {sig}")
    inputs = spec.analog_inputs()
    sensor_in = {}
    for n, inp in inputs.items():
        if inp.sensor:
            sensor_in[inp.sensor] = n
    for s in SENSORS:
        if s not in sensor_in:
            raise BuildError(f"{where}: no multiplexer input is wired to {s}")
    h1 = spec.clock_hz
    # 8251A write recovery (data sheet A.C. note 4: write_recovery_tcy CLK periods between writes)
    rec_s = 0.0
    for u in ("uart1", "uart2"):
        c = spec.devices[u].config
        rec_s = max(rec_s, c.write_recovery_tcy / c.clk_hz)
    rec_cycles = math.ceil(rec_s * h1) + DELAY_MARGIN_CYCLES
    # multiplexer settling: the device model's own formula (t_transition + tau ln(step / tol))
    adc = spec.devices["adc"].config
    lo, hi = RANGES[adc.range_name]
    tol = SETTLE_TOLERANCE_LSB * lsb_volts(adc.range_name)
    mux_dev = Adg506("mux", TestContext(clock_hz=h1), spec.devices["mux"].registers["control"],
                     spec.devices["mux"].config)
    settle_s = max(mux_dev.settle_time(hi - lo, tol, sensor_in[s]) for s in SENSORS)
    settle_cycles = math.ceil(settle_s * h1) + DELAY_MARGIN_CYCLES
    waits = max(r.wait_states for r in spec.regions)
    if waits > 7:
        raise BuildError(f"{where}: a region needs {waits} wait states; the bus control's WTCNT "
                         f"counts at most 7")
    baud = spec.devices["baud"].config
    clkin = spec.clkin_hz
    if clkin != int(clkin):
        raise BuildError(f"{where}: clkin_hz {clkin} is not a whole number of Hz")
    lines = [
        f"; build/board.inc -- generated by firmware/build.py from {spec.path.name}; do not edit.",
        f"; Board {spec.name}: {spec.description}",
        f"CLKIN_HZ .set {int(clkin)}             ; [board] clkin_hz",
        f"BAUD_OSC_HZ .set {int(baud.osc_hz)}    ; [devices.baud] osc_hz (TxC = osc / N)",
        f"IO_PAGE .set {io_base >> 16}             ; I/O base 0x{io_base:06X} >> 16 (AR7)",
    ]
    for (dev, role), a in regs.items():
        lines.append(f"IO_{dev.upper()}_{role.upper()} .set {a - io_base}"
                     f"            ; 0x{a:06X} - I/O base")
    for sig in STATUS_SIGNALS:
        name = "SP_" + sig.replace(".", "_").upper()
        lines.append(f"{name} .set {1 << bits[sig]}           ; status port bit {bits[sig]}")
    lines.append(f"MUX_EN .set {EN_BIT}               ; multiplexer port enable bit "
                 f"(peripherals/adg506.py)")
    for s in SENSORS:
        lines.append(f"MUX_{s.upper()} .set {sensor_in[s]}              ; multiplexer input")
    for pin in ("INT0", "INT1", "INT2"):
        line = spec.interrupts[pin]
        lines.append(f"IE_{line.replace('.', '_').upper()} .set {1 << int(pin[3:])}"
                     f"      ; {pin} <- {line}")
    lines += [
        f"WAIT_STATES_MAX .set {waits}           ; largest wait_states of any region (RDY)",
        f"UART_RECOVERY_CYCLES .set {rec_cycles}     ; 8251A write recovery "
        f"{rec_s * 1e6:.3f} us in H1 cycles (+{DELAY_MARGIN_CYCLES})",
        f"MUX_SETTLE_CYCLES .set {settle_cycles}        ; multiplexer settling "
        f"{settle_s * 1e6:.3f} us (full span to 1/2 LSB) in H1 cycles (+{DELAY_MARGIN_CYCLES})",
        f"RAM0_START .set {mem[VARS_MEMORY].start}    ; 0x{mem[VARS_MEMORY].start:06X}",
        f"RAM1_START .set {mem[STACK_MEMORY].start}    ; 0x{mem[STACK_MEMORY].start:06X}",
        "",
    ]
    return "\n".join(lines)


def _newest(paths) -> float:
    return max(os.path.getmtime(p) for p in paths)


def estimator_defines(estimator: str = DEFAULT_ESTIMATOR) -> dict:
    """The assembler defines selecting an estimator (BuildError for an unknown name)."""
    if estimator not in ESTIMATORS:
        raise BuildError(f"--estimator: {estimator!r} is not one of {', '.join(ESTIMATORS)}")
    return {"ESTIMATOR": ESTIMATORS[estimator]}


def _assemble(text_inc_dir: Path, sections: dict, estimator: str = DEFAULT_ESTIMATOR):
    from emulator.asm import assemble_file  # noqa: PLC0415
    res = assemble_file(MAIN_SOURCE, sections=sections, include_dirs=[str(text_inc_dir)],
                        defines=estimator_defines(estimator))
    if res.errors:
        raise BuildError("firmware assembly failed:\n" + "\n".join(res.errors[:20]))
    return res


def section_map(board=None, out_dir: Path | None = None,
                estimator: str = DEFAULT_ESTIMATOR) -> dict:
    """Section addresses for the firmware on this board (assembles once to size .text)."""
    spec = _spec(board)
    mem = {m.name: m for m in spec.memories}
    out_dir = Path(out_dir) if out_dir else BUILD_DIR
    base = {"vectors": mem[VECTORS_MEMORY].start, ".text": mem[CODE_MEMORY].start}
    first = _assemble(out_dir, base, estimator)
    text = [s for s in first.image.sections if s.name == ".text"][0]
    return dict(base, **{".const": text.address + len(text.words),
                         ".bss": mem[VARS_MEMORY].start})


def build(force: bool = False, board=None, out: Path | str | None = None,
          estimator: str = DEFAULT_ESTIMATOR) -> Path:
    """Build build/imu.out (build/imu-enhanced.out for the enhanced estimator; or `out`) from
    source when a source or the board file is newer than it (always with force); returns the
    image path."""
    from peripherals.boardspec import DEFAULT_BOARD  # noqa: PLC0415
    estimator_defines(estimator)                     # an unknown name: BuildError first
    board_path = Path(board) if board else DEFAULT_BOARD
    out_path = Path(out) if out else BUILD_DIR / IMAGE_NAMES[estimator]
    out_dir = out_path.parent
    if not board_path.is_file():
        raise BuildError(f"{board_path}: no such board file")
    deps = [*SOURCES, board_path]
    stamp = out_path.with_suffix(".board")          # which board the image was built for
    board_id = str(board_path.resolve())
    if not force and out_path.is_file() and os.path.getmtime(out_path) >= _newest(deps) \
            and (out_dir / BOARD_INC).is_file() and stamp.is_file() \
            and stamp.read_text() == board_id:
        return out_path
    out_dir.mkdir(parents=True, exist_ok=True)
    inc = board_include(board_path)
    inc_path = out_dir / BOARD_INC
    if not inc_path.is_file() or inc_path.read_text() != inc:
        _replace_with(inc_path, inc.encode())
    sections = section_map(board_path, out_dir, estimator)
    res = _assemble(out_dir, sections, estimator)
    check_fits(res.image, board_path)
    stem = out_path.with_suffix("")
    _replace_with(Path(str(stem) + ".lst"), res.listing.encode())
    _replace_with(Path(str(stem) + ".map"), res.map.encode())
    from emulator.coff import coff_bytes  # noqa: PLC0415
    _replace_with(out_path, coff_bytes(res.image))
    _replace_with(stamp, board_id.encode())
    return out_path


def _replace_with(path: Path, data: bytes) -> None:
    """Write `data` to a temporary file of its own beside `path` and rename it over `path`: a
    reader (another build, another test process) sees the old file or the new, never a part,
    and an interrupt leaves no temporary file (emulator.files.replacing)."""
    from emulator.files import replacing  # noqa: PLC0415
    with replacing(path, 0o644) as f:
        f.write(data)


def check_fits(image, board=None) -> None:
    """Every section inside the board memory it was meant for."""
    spec = _spec(board)
    mem = {m.name: m for m in spec.memories}
    want = {"vectors": VECTORS_MEMORY, ".text": CODE_MEMORY, ".const": CODE_MEMORY,
            ".bss": VARS_MEMORY}
    for s in image.sections:
        m = mem.get(want.get(s.name, ""))
        if m is None:
            raise BuildError(f"{MAIN_SOURCE}: unexpected section {s.name}")
        if len(s.words) and not (m.start <= s.address and s.address + len(s.words) - 1 <= m.end):
            raise BuildError(f"{MAIN_SOURCE}: section {s.name} (0x{s.address:06X}, "
                             f"{len(s.words)} words) does not fit memory {m.name} "
                             f"(0x{m.start:06X}-0x{m.end:06X}) of {spec.path}")


def main(argv=None) -> int:
    p = argparse.ArgumentParser(prog="python -m firmware",
                                description="Build the IMU firmware image.")
    sub = p.add_subparsers(dest="cmd", required=True)
    b = sub.add_parser("build", help="assemble firmware/imu.asm into a COFF image")
    b.add_argument("-o", "--output", help=f"image path (default {BUILD_DIR / IMAGE_NAME})")
    b.add_argument("--board", help="board file (default: the paper's board)")
    b.add_argument("--force", action="store_true", help="rebuild even when up to date")
    b.add_argument("--estimator", choices=tuple(ESTIMATORS), default=DEFAULT_ESTIMATOR,
                   help="roll/pitch estimator: the paper's Table 4 (default) or the enhanced one")
    args = p.parse_args(argv)
    from emulator.asm.errors import printable  # noqa: PLC0415
    out = Path(args.output) if args.output else BUILD_DIR / IMAGE_NAMES[args.estimator]
    if out.is_dir():                     # checked first: nothing is written beside it
        print(printable(f"firmware build: cannot write {out}: it is a directory"),
              file=sys.stderr)
        return EXIT_ERROR
    try:
        path = build(force=args.force or bool(args.output), board=args.board, out=args.output,
                     estimator=args.estimator)
    except BuildError as e:
        for line in str(e).splitlines() or [""]:
            print(printable(f"firmware build: {line}"), file=sys.stderr)
        return EXIT_ERROR
    except OSError as e:                 # the output (or its directory) cannot be written
        what = e.strerror or str(e)
        if e.filename and not Path(e.filename).name.startswith("."):   # not our temporary file
            what = f"{e.filename}: {what}"
        print(printable(f"firmware build: cannot write {out}: {what}"), file=sys.stderr)
        return EXIT_ERROR
    print(path)
    return 0
