"""Golden traces (frontend/golden.py): record/check round trip, a one-byte change found and
explained, bad files named with their line, the prefix check, the same bytes from both cores and
from two runs, and the shipped files (whole traces) against the project's firmware.
"""
import gzip
import shutil

import pytest

from emulator import ccore

from frontend import golden
from tests.speed import needs_fast_core
from frontend.golden import GOLDEN_DIR, MAGIC, main as golden_main

TRACE = "robot"


def _lines(path):
    return gzip.decompress(path.read_bytes()).decode().split("\n")


def _write_lines(path, lines):
    path.write_bytes(gzip.compress("\n".join(lines).encode(), mtime=0))


def _change_byte_line(path, index: int) -> tuple[int, int]:
    """Rewrite the index-th serial line's byte to another value; returns (old, new)."""
    lines = _lines(path)
    k = lines.index("serial t,uart,byte") + 1 + index
    t, u, b = lines[k].split(",")
    new = (int(b) + 1) % 256
    lines[k] = f"{t},{u},{new}"
    _write_lines(path, lines)
    return int(b), new


def _needs_c():
    if ccore.extension() is None:
        pytest.skip(f"compiled core not available: {ccore.unavailable_reason()}")


@pytest.fixture(scope="module")
def recorded(standin, tmp_path_factory):
    d = tmp_path_factory.mktemp("golden")
    assert golden_main(["record", TRACE, "--image", str(standin), "--dir", str(d),
                        "--seconds", "0.505"]) == 0
    return d


def test_record_writes_the_documented_format(recorded):
    lines = _lines(recorded / f"{TRACE}.golden.gz")
    text = "\n".join(lines)
    assert lines[0] == MAGIC
    assert "# trace: robot" in lines and "# seconds: 0.505" in lines   # shortest repr
    g = golden.parse(text, "x")
    # 0.5 s: frames after ticks 0, 5, ..., 45 (TINT0 k + 1 at (k + 1) x 9.99999 ms, the last at
    # 0.46 s), each done 39.6 ms (+ the ISR, under 1 ms even with wait states) later, the 10th at
    # about 0.4997-0.501 s; the 11th starts after tick 50 at 0.51 s: in 0.505 s 10 frames of 38
    # bytes; complete ticks at 10 ms .. 500 ms: 50
    assert len(g.serial) == 10 * 38 and len(g.ticks) == 50
    assert g.serial[0][1:] == (1, 0xA5)


def test_check_passes_then_finds_a_one_byte_change(recorded, standin, tmp_path, capsys):
    assert golden_main(["check", TRACE, "--image", str(standin), "--dir", str(recorded)]) == 0
    assert "robot: ok" in capsys.readouterr().out
    copy = tmp_path / "g"
    shutil.copytree(recorded, copy)
    old, new = _change_byte_line(copy / f"{TRACE}.golden.gz", 45)   # byte 7 of the 2nd frame
    assert golden_main(["check", TRACE, "--image", str(standin), "--dir", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "byte offset 45" in out
    assert f"expected 0x{new:02X}" in out and f"got 0x{old:02X}" in out
    assert "first difference at t = " in out
    # the frame around it: the got one decodes (counter 1), the changed one fails its checksum
    assert "got frame:      offset 38: counter 1" in out
    assert "expected frame: offset 38:" in out and "checksum" in out


def test_a_different_firmware_is_found_by_its_ticks_and_bytes(recorded, broken, capsys):
    assert golden_main(["check", TRACE, "--image", str(broken), "--dir", str(recorded)]) == 1
    out = capsys.readouterr().out
    assert "first tick difference: tick 0" in out and "note: recorded with image" in out


def test_bad_golden_file_names_file_and_line(recorded, standin, tmp_path, capsys):
    copy = tmp_path / "g"
    shutil.copytree(recorded, copy)
    p = copy / f"{TRACE}.golden.gz"
    lines = _lines(p)
    k = lines.index("serial t,uart,byte") + 3
    lines[k] = lines[k].replace(",1,", ",1,x")
    _write_lines(p, lines)
    assert golden_main(["check", TRACE, "--image", str(standin), "--dir", str(copy)]) == 2
    err = capsys.readouterr().err
    assert f"{p}:{k + 1}:" in err and "Traceback" not in err
    assert golden_main(["check", "nosuchtrace"]) == 2
    assert "not a standard trace" in capsys.readouterr().err
    assert golden_main(["check", TRACE, "--dir", str(tmp_path / "empty"),
                        "--image", str(standin)]) == 2
    assert "no golden file" in capsys.readouterr().err


def _firmware_or_skip():
    from firmware import build as fw
    if not fw.MAIN_SOURCE.is_file():
        pytest.skip("firmware/imu.asm not written yet")


def test_plain_file_is_read_too(recorded, standin, tmp_path, capsys):
    copy = tmp_path / "plain"
    copy.mkdir()
    (copy / f"{TRACE}.golden").write_text("\n".join(_lines(recorded / f"{TRACE}.golden.gz")))
    assert golden_main(["check", TRACE, "--image", str(standin), "--dir", str(copy)]) == 0
    assert "robot: ok" in capsys.readouterr().out


def test_damaged_gzip_is_named(recorded, standin, tmp_path, capsys):
    copy = tmp_path / "g"
    shutil.copytree(recorded, copy)
    p = copy / f"{TRACE}.golden.gz"
    p.write_bytes(p.read_bytes()[:100])
    assert golden_main(["check", TRACE, "--image", str(standin), "--dir", str(copy)]) == 2
    err = capsys.readouterr().err
    assert f"{p}: cannot read" in err and "Traceback" not in err


def test_prefix_check_compares_only_the_beginning(recorded, standin, tmp_path, capsys):
    """--seconds 0.3 on a 0.505 s file: a change in the 10th frame (bytes 342.., sent after
    0.45 s) is past the cut and not seen; one in the 2nd frame is; the whole check sees both."""
    copy = tmp_path / "late"
    shutil.copytree(recorded, copy)
    _change_byte_line(copy / f"{TRACE}.golden.gz", 9 * 38 + 5)
    args = ["check", TRACE, "--image", str(standin), "--dir", str(copy)]
    assert golden_main(args + ["--seconds", "0.3"]) == 0
    out = capsys.readouterr().out
    assert "robot: ok" in out and "0.3 s of 0.505" in out
    assert golden_main(args) == 1
    assert f"byte offset {9 * 38 + 5}" in capsys.readouterr().out
    early = tmp_path / "early"
    shutil.copytree(recorded, early)
    _change_byte_line(early / f"{TRACE}.golden.gz", 45)
    assert golden_main(["check", TRACE, "--image", str(standin), "--dir", str(early),
                        "--seconds", "0.3"]) == 1
    assert "byte offset 45" in capsys.readouterr().out
    assert golden_main(args + ["--seconds", "0.6"]) == 2
    assert "holds only 0.505 s" in capsys.readouterr().err


def test_prefix_rule_by_hand():
    """Bytes before seconds - PREFIX_MARGIN_S by their time, ticks by their end (start + cycles,
    at clkin / 2 cycles per second)."""
    g = golden.Golden("x", 1.0, "b clkin_hz=2000", "", [("0.100000000", 1, 1),
                                                        ("0.979999999", 1, 2),
                                                        ("0.980000000", 1, 3)],
                      [(900, 79), (900, 80), (10, 5)])
    p = golden.prefix(g, 1.0)          # cut 0.98 s = cycle 980 (1000 cycles per second)
    assert [b for _, _, b in p.serial] == [1, 2]
    assert p.ticks == [(900, 79), (10, 5)]


def test_two_runs_and_both_cores_write_the_same_bytes(standin, tmp_path):
    _needs_c()
    files = []
    for k, core in enumerate(("c", "c", "python")):
        d = tmp_path / f"run{k}"
        assert golden_main(["record", TRACE, "--image", str(standin), "--dir", str(d),
                            "--seconds", "0.3", "--core", core]) == 0
        files.append((d / f"{TRACE}.golden.gz").read_bytes())
    assert files[0] == files[1] == files[2]


def test_core_option_errors(standin, capsys):
    assert golden_main(["check", TRACE, "--core", "fortran"]) == 2
    assert "unknown core 'fortran'" in capsys.readouterr().err


@needs_fast_core
def test_shipped_golden_files_match_the_firmware(capsys):
    """Every standard trace's golden file, the whole trace, against the project's firmware on the
    default core.  When the firmware changes on purpose: python -m emulator golden record."""
    _firmware_or_skip()
    rc = golden_main(["check"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert out.count(": ok (") == len(golden.trace_names([]))


@pytest.mark.parametrize("trace", ["static", "robot", "broad-10_undisturbed_slow_translation_A"])
def test_shipped_golden_beginnings_on_the_python_core(trace, capsys):
    """The reference core against the same files: their first 2 s (the whole files under
    FULL_TRACES=1)."""
    _firmware_or_skip()
    from tests.firmware.fwharness import FULL
    args = ["check", trace, "--core", "python"] + ([] if FULL else ["--seconds", "2"])
    rc = golden_main(args)
    out = capsys.readouterr().out
    assert rc == 0, out


def test_shipped_golden_one_byte_change_on_a_copy(tmp_path, capsys):
    _firmware_or_skip()
    copy = tmp_path / "g"
    copy.mkdir()
    shutil.copy(GOLDEN_DIR / f"{TRACE}.golden.gz", copy)
    old, new = _change_byte_line(copy / f"{TRACE}.golden.gz", 100)
    assert golden_main(["check", TRACE, "--dir", str(copy), "--seconds", "1"]) == 1
    out = capsys.readouterr().out
    assert "byte offset 100" in out and f"expected 0x{new:02X}" in out
    assert "got frame:      offset 76: counter 2" in out


def test_a_golden_file_past_the_size_cap_is_refused(tmp_path, monkeypatch):
    import gzip as _gzip
    monkeypatch.setattr(golden, "MAX_GOLDEN_BYTES", 1000)
    p = tmp_path / "bomb.golden.gz"
    p.write_bytes(_gzip.compress(b"\0" * 100_000))
    with pytest.raises(golden.GoldenError, match="larger than 1,000 bytes"):
        golden.read(p)


def _golden_text(serial, ticks):
    return "\n".join([golden.MAGIC, "# trace: t", "# seconds: 1.0", "# board: b", "# image: i",
                      "serial t,uart,byte", *serial, "ticks start_cycle,cycles", *ticks,
                      "end"]) + "\n"


@pytest.mark.parametrize("serial, ticks, line, what", [
    (["0.1,1,65", "0.2,1"], [], 8, "expected 't,uart,byte'"),
    (["0.1,1,65", "0.2,1,65,7"], [], 8, "expected 't,uart,byte'"),
    (["0.1,1,65", "0.2,1,300"], [], 8, "(byte 0..255)"),
    (["0.1,1,65", "soon,1,3"], [], 8, "expected 't,uart,byte'"),
    (["0.1,1,65", "ticksX"], [], 8, "expected 'ticks start_cycle,cycles'"),
    (["0.1,1,65"], ["10,5", "20"], 10, "expected 'start_cycle,cycles'"),
    (["0.1,1,65"], ["10,5", "20,x"], 10, "expected 'start_cycle,cycles'"),
])
def test_a_bad_golden_line_is_named_whatever_the_size_of_the_file(serial, ticks, line, what):
    # the columns are read at once when every line is right; a wrong one is still named
    with pytest.raises(golden.GoldenError) as e:
        golden.parse(_golden_text(serial, ticks), "g.golden")
    assert str(e.value).startswith(f"g.golden:{line}: ") and what in str(e.value)


def test_golden_columns_read_at_once_keep_the_time_text():
    g = golden.parse(_golden_text(["0.100000000,1,65", "1e-3,2,0", " 2.5,1,255"],
                                  ["10,5", "-3, 7"]), "g.golden")
    assert g.serial == [("0.100000000", 1, 65), ("1e-3", 2, 0), (" 2.5", 1, 255)]
    assert g.ticks == [(10, 5), (-3, 7)]
    h = golden.parse(_golden_text(["0.1,1,65"], []), "g.golden", header_only=True)
    assert (h.trace, h.seconds, h.board, h.image, h.serial, h.ticks) == ("t", 1.0, "b", "i", [], [])
