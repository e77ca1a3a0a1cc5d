"""`python -m emulator dis` on the GNU-linked COFF sample (tests/data/coff/sample.asm).

Expected words: tests/data/coff/expected.tsv (GNU tic4x as + ld).  Expected texts: the sample's own
source lines, as GNU's objdump spells them (hand-checked: `ldp table` is LDIU 1,DP since table is
0x10001; `ldi table, ar0` is direct @0x1; `bnz loop` is BNE to 0x44).
"""
import subprocess
import sys
from pathlib import Path

COFF = Path(__file__).resolve().parent.parent / "data" / "coff"


def run(*args):
    return subprocess.run([sys.executable, "-m", "emulator", *args], capture_output=True, text=True)


def test_dis_coff_sample_code_and_data():
    p = run("dis", str(COFF / "sample-coff2.out"))
    assert p.returncode == 0, p.stderr
    lines = p.stdout.splitlines()
    expected_code = [
        "000040: 50700001  ldiu 1,dp",
        "000041: 08200000  ldi @0x0,r0",
        "000042: 08610000  ldi 0,r1",
        "000043: 08280001  ldi @0x1,ar0",
        "loop:",
        "000044: 02412001  addi *ar0++(1),r1",
        "000045: 18600001  subi 1,r0",
        "000046: 6a06fffd  bne loop",
        "000047: 15210006  sti r1,@0x6",
        "000048: 07621200  ldf 2.5,r2",
        "000049: 24830202  mpyf r2,r2,r3",
        "00004a: 06000000  idle",
    ]
    i = lines.index(expected_code[0])
    assert lines[i:i + len(expected_code)] == expected_code
    # data sections print as words, not as instructions
    assert "010005: 01490fdb  .word 0x01490fdb" in lines
    assert "000000: 00000040  .word 0x00000040" in lines


def test_dis_start_count_and_all():
    p = run("dis", str(COFF / "sample-coff0.out"), "--start", "0x44", "--count", "2")
    assert p.returncode == 0
    body = [ln for ln in p.stdout.splitlines() if not ln.endswith(":")]
    assert body == ["000044: 02412001  addi *ar0++(1),r1", "000045: 18600001  subi 1,r0"]
    p = run("dis", str(COFF / "sample-coff1.out"), "--all", "--start", "0x10001", "--count", "1")
    assert "010001: 0000000a  .word 0x0000000a    ; illegal: ar2 where the instruction needs R0-R7" \
        in p.stdout


def test_dis_missing_file_is_a_clean_error():
    p = run("dis", "no/such/file.out")
    assert p.returncode != 0
    assert "no/such/file.out" in p.stderr and "Traceback" not in p.stderr


def test_dis_relocatable_object_is_refused_cleanly():
    p = run("dis", str(COFF / "sample.o"))
    assert p.returncode == 2
    assert "sample.o" in p.stderr and "unrelocated" in p.stderr and "Traceback" not in p.stderr
