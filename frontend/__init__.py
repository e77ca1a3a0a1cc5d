"""The front end: the commands and reports around the board (the top layer).

    board_run   `python -m emulator run` on the board: the run, its results and summary
    budget      the 10 ms loop's cycle budget, from the CPU's counters and log
    golden      golden-trace regression files (`golden check` / `record`)
    batch       many board runs, one report (`batch`, optionally on a Dask cluster)
    debug       the debugger (gdb's commands; snapshots, waveforms)
    vcd         Value Change Dump waveforms of the board's signals
    plot        PNG plots (the optional `plot` extra)
    navbench    the estimators beside open-source AHRS libraries (`make navbench`)
    outdir      output folders written whole or not at all
    textout     fast exact text for the long outputs

Layers point one way: the chip (emulator/) <- the board (peripherals/) <- the firmware build and
model (firmware/) <- this package.  Nothing below imports it; the chip's command line
(emulator/cli.py, emulator/run.py) names its commands as module paths and imports them only
when one is asked for.
"""
