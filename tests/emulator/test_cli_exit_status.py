"""`asm`, `dis` and `firmware build` on bad input: status 2 (as `run`), one line per problem on
stderr, never a traceback; endless inputs refused at a size limit; control characters escaped."""
from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from emulator import disasm
from emulator.asm import main as asm_main

ROOT = Path(__file__).resolve().parents[2]
HAS_DEV_ZERO = os.path.exists("/dev/zero")


def emulator(*args):
    return subprocess.run([sys.executable, "-m", "emulator", *map(str, args)], cwd=ROOT,
                          capture_output=True, text=True)


def _one_clean_line(err: str) -> str:
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, lines
    return lines[0]


# -- asm -----------------------------------------------------------------------------------------
def test_asm_missing_source(tmp_path, capsys):
    src = tmp_path / "no.asm"
    assert asm_main([str(src), "-o", str(tmp_path / "o.out")]) == 2
    lines = capsys.readouterr().err.splitlines()
    assert lines[0] == f"{src}:0: cannot read '{src}': No such file or directory"


def test_asm_source_is_a_directory(tmp_path, capsys):
    assert asm_main([str(tmp_path), "-o", str(tmp_path / "o.out")]) == 2
    assert f"cannot read '{tmp_path}': Is a directory" in capsys.readouterr().err


def test_asm_errors_one_line_each_then_summary(tmp_path):
    src = tmp_path / "bad.asm"
    src.write_text("\tnop\n\tfoo\n\t.space 0x7fffffff\n")
    p = emulator("asm", src, "-o", tmp_path / "o.out")
    assert p.returncode == 2
    assert "Traceback" not in p.stderr
    lines = p.stderr.splitlines()
    assert lines[0] == f"{src}:2: unknown mnemonic 'foo'"
    assert lines[1].startswith(f"{src}:3: '.space' of 2147483647 words")
    assert lines[2] == f"{src}: 2 errors, no output written"
    assert len(lines) == 3 and not (tmp_path / "o.out").exists()


def test_asm_output_is_a_directory(tmp_path, capsys):
    src = tmp_path / "a.asm"
    src.write_text("\tnop\n")
    assert asm_main([str(src), "-o", str(tmp_path)]) == 2
    assert _one_clean_line(capsys.readouterr().err).startswith(f"{tmp_path}: cannot write file")


@pytest.mark.skipif(not HAS_DEV_ZERO, reason="needs /dev/zero")
def test_asm_endless_source_is_refused():
    p = emulator("asm", "/dev/zero", "-o", os.devnull)
    assert p.returncode == 2
    lines = p.stderr.splitlines()
    assert lines[0] == ("/dev/zero:0: '/dev/zero' is too large: an assembler source is at most "
                        "64 MiB (MAX_SOURCE_BYTES)")
    assert "Traceback" not in p.stderr


def test_asm_file_name_with_control_characters_is_escaped(tmp_path, capsys):
    src = tmp_path / "x\x1b[2J.asm"
    assert asm_main([str(src), "-o", str(tmp_path / "o.out")]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "x\\x1b[2J.asm" in err


# -- dis -----------------------------------------------------------------------------------------
def test_dis_missing_file(tmp_path, capsys):
    path = tmp_path / "none.out"
    assert disasm.main([str(path)]) == 2
    assert _one_clean_line(capsys.readouterr().err) == \
        f"error: {path}: cannot read file: No such file or directory"


def test_dis_directory(tmp_path, capsys):
    assert disasm.main([str(tmp_path)]) == 2
    assert _one_clean_line(capsys.readouterr().err) == \
        f"error: {tmp_path}: cannot read file: Is a directory"


def test_dis_malformed_image(tmp_path, capsys):
    bad = tmp_path / "odd.bin"
    bad.write_bytes(b"\x01\x02\x03\x04\x05")
    assert disasm.main([str(bad)]) == 2
    line = _one_clean_line(capsys.readouterr().err)
    assert line.startswith(f"error: {bad}: offset 4 (0x4): raw binary length 5 is not a multiple")


def test_dis_truncated_coff(tmp_path, capsys):
    bad = tmp_path / "cut.out"
    bad.write_bytes(b"\xc2\x00\x01")
    assert disasm.main([str(bad)]) == 2
    assert _one_clean_line(capsys.readouterr().err).startswith(f"error: {bad}: ")


def test_dis_bad_argument_is_one_line(capsys):
    assert disasm.main(["x.out", "--count", "many"]) == 2
    assert _one_clean_line(capsys.readouterr().err) == \
        "error: dis: argument --count: invalid int value: 'many'"


def test_dis_subprocess_status(tmp_path):
    p = emulator("dis", tmp_path / "missing.out")
    assert p.returncode == 2
    assert _one_clean_line(p.stderr).startswith("error: ")


@pytest.mark.skipif(not HAS_DEV_ZERO, reason="needs /dev/zero")
@pytest.mark.parametrize("fmt", [None, "bin", "coff", "hex"])
def test_dis_endless_input_is_refused(fmt):
    # the image loader reads at most its size limit (emulator.image), and dis reports that
    args = ["dis", "/dev/zero"] + (["--format", fmt] if fmt else [])
    p = emulator(*args)
    assert p.returncode == 2
    line = _one_clean_line(p.stderr)
    assert line.startswith("error: /dev/zero: ") and "larger than" in line


def test_dis_control_characters_escaped(tmp_path, capsys):
    path = tmp_path / "e\x1b]0;t\x07.out"
    assert disasm.main([str(path)]) == 2
    err = capsys.readouterr().err
    assert "\x1b" not in err and "\x07" not in err and "e\\x1b]0;t\\x07.out" in err


# -- firmware build ------------------------------------------------------------------------------
def test_firmware_build_output_is_a_directory(tmp_path, capsys):
    from firmware.build import main
    assert main(["build", "-o", str(tmp_path)]) == 2
    assert _one_clean_line(capsys.readouterr().err) == \
        f"firmware build: cannot write {tmp_path}: it is a directory"
    assert list(tmp_path.iterdir()) == []


def test_firmware_build_output_under_a_file(tmp_path, capsys):
    from firmware.build import main
    (tmp_path / "plain").write_text("")
    out = tmp_path / "plain" / "imu.out"
    assert main(["build", "-o", str(out)]) == 2
    line = _one_clean_line(capsys.readouterr().err)
    assert line.startswith(f"firmware build: cannot write {out}: ")


@pytest.mark.skipif(hasattr(os, "geteuid") and os.geteuid() == 0,
                    reason="root can write into a read-only directory")
def test_firmware_build_read_only_directory(tmp_path, capsys):
    from firmware.build import main
    ro = tmp_path / "ro"
    ro.mkdir()
    ro.chmod(0o555)
    try:
        assert main(["build", "-o", str(ro / "imu.out")]) == 2
    finally:
        ro.chmod(0o755)
    line = _one_clean_line(capsys.readouterr().err)
    assert line.startswith(f"firmware build: cannot write {ro / 'imu.out'}: ")


def test_firmware_build_unwritable_output_reported(tmp_path, monkeypatch, capsys):
    # as a non-root user would see for a read-only directory
    import firmware.build as fb

    def refuse(path, data):
        raise PermissionError(13, "Permission denied", str(path))
    monkeypatch.setattr(fb, "_replace_with", refuse)
    out = tmp_path / "imu.out"
    assert fb.main(["build", "-o", str(out)]) == 2
    line = _one_clean_line(capsys.readouterr().err)
    assert line.startswith(f"firmware build: cannot write {out}: ") and \
        line.endswith("Permission denied")


def test_firmware_build_bad_board(tmp_path, capsys):
    from firmware.build import main
    assert main(["build", "-o", str(tmp_path / "x.out"), "--board",
                 str(tmp_path / "none.toml")]) == 2
    assert _one_clean_line(capsys.readouterr().err) == \
        f"firmware build: {tmp_path / 'none.toml'}: no such board file"


def test_asm_output_is_replaced_whole_and_a_symlink_is_not_followed(tmp_path):
    import subprocess
    import sys
    src = tmp_path / "ok.asm"
    src.write_text("        .text\nstart:  ldi 1, r0\n        idle\n")
    victim = tmp_path / "victim.bin"
    victim.write_bytes(b"keep")
    out = tmp_path / "prog.out"
    out.symlink_to(victim)
    p = subprocess.run([sys.executable, "-m", "emulator", "asm", str(src), "-o", str(out)],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert victim.read_bytes() == b"keep"
    assert not out.is_symlink() and out.stat().st_size > 0
    assert not [q for q in tmp_path.iterdir() if q.name.startswith(".prog.out.")]
