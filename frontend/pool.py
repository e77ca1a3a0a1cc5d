"""Many runs on a pool of worker processes: the batch's and `golden check --jobs`'s.

    parse_jobs(text, tasks)                        # --jobs: the worker count, or JobsError
    rounds(tasks, jobs, on_row, fn, failed_row)    # fn(task) for each, on_row(result) as they end
"""
from __future__ import annotations

import os

#: tries of a run whose worker died (the first and one more)
TRIES = 2


class JobsError(ValueError):
    """A bad --jobs (the message names the option)."""


def parse_jobs(text: str | None, tasks: int) -> int:
    """--jobs: worker processes (default: every core), never more than the tasks."""
    from .board_run import BoardRunError, _count
    if text is None:
        return max(1, min(tasks, os.cpu_count() or 1))
    try:
        v = _count(text, "--jobs", 1)
    except BoardRunError as e:
        raise JobsError(str(e)) from None
    return min(v, max(1, tasks))


def rounds(tasks, jobs, on_row, fn, failed_row):
    """Run fn on each task (dicts with "key" and "index") on a pool of `jobs` processes, giving
    each result to on_row; a task whose worker died is tried again (TRIES in all) in a fresh pool,
    then reported as failed_row(task, reason); an exception in fn fails that task only."""
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool
    tries = {t["key"]: 0 for t in tasks}
    todo = list(tasks)
    while todo:
        lost = []
        with ProcessPoolExecutor(max_workers=max(1, min(jobs, len(todo)))) as pool:
            futures = {pool.submit(fn, t): t for t in todo}
            for f in as_completed(futures):
                t = futures[f]
                try:
                    row = f.result()
                except BrokenProcessPool:
                    tries[t["key"]] += 1
                    lost.append(t)
                    continue
                except Exception as e:         # a bug in a run: that run fails, the rest go on
                    row = failed_row(t, f"error: {type(e).__name__}: {e}")
                on_row(row)
        todo = []
        for t in sorted(lost, key=lambda t: t["index"]):
            if tries[t["key"]] >= TRIES:
                on_row(failed_row(t, f"worker died ({TRIES} tries)"))
            else:
                todo.append(t)
