"""Ctrl-C at a chosen place: KeyboardInterrupt raised just after an os function has done its
work (Python raises it between any two bytecodes, so also there)."""
import os


def ctrl_c_after(monkeypatch, where: str) -> None:
    """The next call of os.<where> does its work, then Ctrl-C comes (a descriptor from os.open
    and a file from os.fdopen are closed first, as the interrupted caller's clean-up could not);
    the calls after it (the clean-up's) work as usual."""
    real = getattr(os, where)
    done = []

    def then_ctrl_c(*args, **kwargs):
        result = real(*args, **kwargs)
        if done:
            return result
        done.append(True)
        if where == "open":
            os.close(result)
        elif where == "fdopen":
            result.close()
        raise KeyboardInterrupt

    monkeypatch.setattr(os, where, then_ctrl_c)
