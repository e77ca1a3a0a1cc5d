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


def test_no_module_imports_a_layer_above_its_own():
    assert upward_imports() == []


def test_the_check_sees_an_upward_import(tmp_path):
    for package in LAYERS:
        (tmp_path / package).mkdir()
    (tmp_path / "emulator" / "a.py").write_text("def f():\n    from frontend import board_run\n")
    (tmp_path / "peripherals" / "b.py").write_text("import traces\nimport firmware.model\n")
    assert upward_imports(tmp_path) == ["emulator/a.py:2: frontend", "peripherals/b.py:2: firmware.model"]
