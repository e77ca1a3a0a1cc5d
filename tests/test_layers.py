"""Layers point one way: the chip (emulator/) <- the sensor traces (traces/) <- the board
(peripherals/) <- the firmware's build and model (firmware/) <- the front end (frontend/).
No module imports a package of a layer above its own, not even inside a function (the chip's
command line names the front end's commands as module paths: strings, not imports)."""
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LAYERS = ("emulator", "traces", "peripherals", "firmware", "frontend")


def upward_imports(root: Path = ROOT) -> list[str]:
    rank = {name: k for k, name in enumerate(LAYERS)}
    found = []
    for package in LAYERS:
        for path in sorted((root / package).rglob("*.py")):
            for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
                if isinstance(node, ast.Import):
                    names = [a.name for a in node.names]
                elif isinstance(node, ast.ImportFrom) and node.level == 0 and node.module:
                    names = [node.module]
                else:
                    continue
                for name in names:
                    top = name.split(".")[0]
                    if rank.get(top, -1) > rank[package]:
                        found.append(f"{path.relative_to(root)}:{node.lineno}: {name}")
    return found


def import_cycles(packages, root: Path = ROOT) -> list[list[str]]:
    """The module groups of `packages` that import one another in a circle (imports inside
    functions count too): the strongly connected components of the import graph."""
    mods = {}
    for package in packages:
        for path in (root / package).rglob("*.py"):
            name = ".".join(path.relative_to(root).with_suffix("").parts)
            mods[name.removesuffix(".__init__")] = path
    graph = {m: set() for m in mods}
    for m, path in mods.items():
        pkg = m if path.name == "__init__.py" else m.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = pkg.split(".")[:len(pkg.split(".")) - node.level + 1] if node.level else []
                mod = ".".join(base + ([node.module] if node.module else []))
                subs = [f"{mod}.{a.name}" for a in node.names]
                # `from package import submodule` imports the submodule; a name that is not one
                # is the package's (its __init__)
                targets = subs + ([mod] if not all(t in mods for t in subs) else [])
            else:
                continue
            graph[m] |= {t for t in targets if t in mods and t != m}
    # Tarjan's algorithm, iteratively
    index, low, on, stack, out = {}, {}, set(), [], []
    for start in sorted(graph):
        if start in index:
            continue
        work = [(start, iter(sorted(graph[start])))]
        index[start] = low[start] = len(index)
        stack.append(start)
        on.add(start)
        while work:
            v, it = work[-1]
            w = next(it, None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = len(index)
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(graph[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = []
                while True:
                    w = stack.pop()
                    on.discard(w)
                    comp.append(w)
                    if w == v:
                        break
                if len(comp) > 1:
                    out.append(sorted(comp))
    return sorted(out)


def test_no_package_has_an_import_circle():
    assert import_cycles(LAYERS) == []


def test_the_circle_check_sees_a_circle(tmp_path):
    (tmp_path / "emulator").mkdir()
    (tmp_path / "emulator" / "a.py").write_text("from .b import x\n")
    (tmp_path / "emulator" / "b.py").write_text("def f():\n    from emulator import a\n")
    (tmp_path / "emulator" / "c.py").write_text("from . import a\n")
    assert import_cycles(["emulator"], tmp_path) == [["emulator.a", "emulator.b"]]


def test_the_circle_check_tells_a_submodule_from_a_package_name(tmp_path):
    # `from . import d` imports the module d; `from . import VALUE` is the package's __init__
    (tmp_path / "emulator").mkdir()
    (tmp_path / "emulator" / "__init__.py").write_text("from .d import f\nVALUE = 1\n")
    (tmp_path / "emulator" / "d.py").write_text("def f():\n    from . import e\n")
    (tmp_path / "emulator" / "e.py").write_text("from . import d\n")
    (tmp_path / "emulator" / "g.py").write_text("from . import VALUE\n")
    assert import_cycles(["emulator"], tmp_path) == [["emulator.d", "emulator.e"]]
    (tmp_path / "emulator" / "d.py").write_text("def f():\n    from . import g\n")
    (tmp_path / "emulator" / "e.py").write_text("")
    assert import_cycles(["emulator"], tmp_path) == [["emulator", "emulator.d", "emulator.g"]]


def test_no_module_imports_a_layer_above_its_own():
    assert upward_imports() == []


def test_the_check_sees_an_upward_import(tmp_path):
    for package in LAYERS:
        (tmp_path / package).mkdir()
    (tmp_path / "emulator" / "a.py").write_text("def f():\n    from frontend import board_run\n")
    (tmp_path / "peripherals" / "b.py").write_text("import traces\nimport firmware.model\n")
    assert upward_imports(tmp_path) == ["emulator/a.py:2: frontend", "peripherals/b.py:2: firmware.model"]
