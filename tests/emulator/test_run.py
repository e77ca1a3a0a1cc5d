"""The bare runner: small programs assembled with our assembler, run through
`python -m emulator run --bare` (in-process main()), JSON checked by hand-worked values."""
import json

from emulator.asm import assemble
from emulator.imagefile import write_coff
from emulator.run import main


def build(tmp_path, src, name="p.out"):
    res = assemble(src, "p.asm")
    assert not res.errors, res.errors
    path = tmp_path / name
    write_coff(res.image, str(path))
    return str(path)


SUM = """
        .text
start:  ldi 0, r0
        ldi 9, ar0          ; sum 1..10
        ldi 1, r1
loop:   addi r1, r0
        addi 1, r1
        db ar0, loop
        float r0, r2
        idle
"""


def test_json_state(tmp_path, capsys):
    p = build(tmp_path, SUM)
    rc = main(["--bare", p, "--entry", "start", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc == 0 and out["halt_reason"] == "idle"
    assert out["R0"] == "0x0000000037"                 # 55; exponent byte still 00
    # FLOAT 55 = 1.71875 x 2^5: exponent 05, mantissa (0.71875 * 2^31) = 0x5C000000
    assert out["R2"] == "0x055c000000" and out["R2f"] == 55.0
    assert out["AR0"] == "0x00ffffff"
    # 3 LDI + 10 x (ADDI, ADDI, DB) + FLOAT + IDLE
    assert out["instructions"] == 3 + 30 + 2
    assert out["cycles"] == 3 + 10 * (1 + 1 + 4) + 1 + 1
    assert out["PC"] == "0x00000008"            # after the IDLE at 7
    for k in ("IE", "IF", "IOF", "RS", "RE", "RC", "ST", "SP", "DP", "BK", "IR0", "IR1"):
        assert k in out


def test_reset_vector_start(tmp_path, capsys):
    src = """
        .sect "vectors"
        .word go
        .text
go:     ldi 7, r3
        idle
"""
    res = assemble(src, "p.asm", sections={"vectors": 0, ".text": 0x40})
    path = tmp_path / "v.out"
    write_coff(res.image, str(path))
    assert main(["--bare", str(path), "--json"]) == 0
    assert json.loads(capsys.readouterr().out)["R3"] == "0x0000000007"


def test_illegal_reports_address_word_reason(tmp_path, capsys):
    p = build(tmp_path, """
        .text
start:  nop
        .word 0FFFFFFFFh
""")
    rc = main(["--bare", p, "--entry", "start", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc != 0 and out["halt_reason"] == "illegal"
    assert out["address"] == "0x00000001" and out["word"] == "0xffffffff" and out["reason"]


def test_max_cycles(tmp_path, capsys):
    p = build(tmp_path, """
        .text
start:  br start
""")
    rc = main(["--bare", p, "--entry", "start", "--max-cycles", "40", "--json"])
    out = json.loads(capsys.readouterr().out)
    assert rc != 0 and out["halt_reason"] == "max-cycles" and out["cycles"] == 40


def test_break_and_text_dump(tmp_path, capsys):
    p = build(tmp_path, SUM)
    rc = main(["--bare", p, "--entry", "start", "--break", "loop"])
    text = capsys.readouterr().out
    assert rc != 0 and "halt: break" in text and "PC 0x00000003" in text


def test_trace_file(tmp_path, capsys):
    p = build(tmp_path, """
        .text
start:  ldi 5, r0
        addi 3, r0
        idle
""")
    tr = tmp_path / "t.txt"
    assert main(["--bare", p, "--entry", "start", "--trace", str(tr)]) == 0
    lines = tr.read_text().splitlines()
    assert len(lines) == 3
    assert "000000" in lines[0] and "ldi 5,r0" in lines[0] and "r0=0x0000000005" in lines[0]
    assert "r0=0x0000000008" in lines[1] and lines[1].endswith("+1")


def test_user_errors_exit_2(tmp_path, capsys):
    assert main(["--bare", str(tmp_path / "missing.out")]) == 2
    assert "missing.out" in capsys.readouterr().err
    p = build(tmp_path, SUM)
    assert main(["--bare", p, "--entry", "nosuchlabel"]) == 2
    assert "nosuchlabel" in capsys.readouterr().err
    assert main(["--bare", p, "--max-cycles", "lots"]) == 2
    assert main(["--bare"]) == 2               # --bare needs an image (no arguments = board run)


def test_cli_dispatch(tmp_path):
    import subprocess
    import sys
    p = build(tmp_path, SUM)
    r = subprocess.run([sys.executable, "-m", "emulator", "run", "--bare", p, "--entry",
                        "start", "--json"], capture_output=True, text=True, cwd="/work/main")
    assert r.returncode == 0 and json.loads(r.stdout)["R0"] == "0x0000000037"
