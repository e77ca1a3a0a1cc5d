"""frontend/pgo.py, the profile-guided rebuild of the compiled core that `make` runs: its steps'
decisions with the compiles and child runs replaced, and its workload's digest (the check that
the optimised module computes what the plain one does compares two of them)."""
import re
from types import SimpleNamespace

import pytest

from emulator import ccore
from frontend import pgo

needs_ccore = pytest.mark.skipif(ccore.extension() is None,
                                 reason=f"compiled core: {ccore.unavailable_reason()}")


@needs_ccore
def test_the_workload_digest_is_the_same_twice_and_changes_with_the_results(monkeypatch):
    first, second = pgo.workload(), pgo.workload()
    assert re.fullmatch(r"[0-9a-f]{64}", first) and first == second
    monkeypatch.setattr(pgo, "TRAIN_UNTIMED_S", pgo.TRAIN_UNTIMED_S / 2)
    assert pgo.workload() != first


@pytest.fixture
def fake(tmp_path, monkeypatch):
    """build() with a module file in tmp_path, the compiles and the child workloads faked."""
    installed = tmp_path / "_c31.so"
    installed.write_bytes(b"plain")
    monkeypatch.setattr(pgo, "WORK", tmp_path / "work")
    monkeypatch.setattr(ccore, "extension", lambda: SimpleNamespace(__file__=str(installed)))
    monkeypatch.setattr(pgo, "_is_gcc", lambda cc: True)
    calls = []

    def compile_(flags):
        calls.append(flags)
        out = tmp_path / f"built{len(calls)}.so"
        out.write_bytes(b"instrumented" if "generate" in flags else b"optimised")
        return out

    digests = {"plain": "a" * 64, "optimised": "a" * 64}

    def child(module):
        if module is not None and module.read_bytes() == b"instrumented":
            (pgo.WORK / "profile" / "module.gcda").write_bytes(b"counts")
            return "b" * 64
        return digests["plain" if module is None else module.read_bytes().decode()]
    monkeypatch.setattr(pgo, "_compile", compile_)
    monkeypatch.setattr(pgo, "_child_workload", child)
    return SimpleNamespace(installed=installed, calls=calls, digests=digests)


def test_the_optimised_module_replaces_the_plain_one_when_its_results_are_the_same(fake, capsys):
    assert pgo.main([]) == 0
    assert fake.installed.read_bytes() == b"optimised"
    assert [("generate" in f, "use" in f) for f in fake.calls] == [(True, False), (False, True)]
    assert "profile-guided build of the compiled core installed" in capsys.readouterr().err


def test_different_results_keep_the_plain_module(fake, capsys):
    fake.digests["optimised"] = "c" * 64
    assert pgo.main([]) == 0
    assert fake.installed.read_bytes() == b"plain"
    assert re.search(r"differ from the plain one's .*the plain compiled core stays",
                     capsys.readouterr().err)


def test_a_failed_compile_keeps_the_plain_module(fake, monkeypatch, capsys):
    def fail(flags):
        raise RuntimeError("the compile failed: gcc: error")
    monkeypatch.setattr(pgo, "_compile", fail)
    assert pgo.main([]) == 0
    assert fake.installed.read_bytes() == b"plain"
    assert "the compile failed: gcc: error); the plain compiled core stays" in \
        capsys.readouterr().err


def test_without_gcc_nothing_is_built(fake, monkeypatch, capsys):
    monkeypatch.setattr(pgo, "_is_gcc", lambda cc: False)
    monkeypatch.setenv("CC", "clang")
    assert pgo.main([]) == 0
    assert fake.installed.read_bytes() == b"plain" and fake.calls == []
    assert "it needs GCC (the compiler is clang)" in capsys.readouterr().err


def test_without_the_compiled_core_nothing_is_built(monkeypatch, capsys):
    monkeypatch.setattr(ccore, "extension", lambda: None)
    monkeypatch.setattr(ccore, "unavailable_reason", lambda: "the compiled core is not built (x)")
    monkeypatch.setattr(pgo, "_compile", lambda flags: pytest.fail("compiled"))
    assert pgo.main([]) == 0
    assert "no profile-guided build: the compiled core is not built (x)" in capsys.readouterr().err


def test_a_compiler_is_gcc_only_when_it_says_so(tmp_path):
    assert not pgo._is_gcc(str(tmp_path / "no-such-compiler"))
    assert not pgo._is_gcc("/bin/false")
