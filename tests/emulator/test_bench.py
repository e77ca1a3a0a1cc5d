"""`python -m emulator bench` runs its kernels and prints the host reference beside them."""
import re

from emulator.bench import main


def test_bench_prints_the_host_reference_and_each_kernel(capsys):
    # (enough iterations that a loaded machine's Python core still prints a rate above 0.00)
    assert main(["--runs", "1", "--iterations", "2000", "--timing", "both"]) == 0
    out = capsys.readouterr().out.splitlines()
    assert re.fullmatch(r"host reference: sum\(range\(10,000,000\)\) in \d+ ms .*", out[0])
    kernels = [line for line in out if "M instructions/s" in line]
    # untimed and timed for both loops, and the integer loop from external memory
    assert [k.split("  ")[1].strip() for k in kernels] == [
        "integer/AR loop", "integer/AR loop, timed", "float MAC loop (MPYF3||ADDF3)",
        "float MAC loop (MPYF3||ADDF3), timed", "integer/AR loop, timed ext2"]
    for k in kernels:
        assert float(re.search(r"([\d.]+) M instructions/s", k).group(1)) > 0
