"""The package's layering: models do not import each other (issue 6: the channel <-> model cycle)."""

import ast
from pathlib import Path

import streamer

PKG = Path(streamer.__file__).parent


def _imports(path: Path) -> set[str]:
    tree = ast.parse(path.read_text())
    out = set()
    for node in ast.walk(tree):  # function-level (lazy) imports count too
        if isinstance(node, ast.ImportFrom) and node.level == 1 and node.module:
            out.add(node.module.split(".")[0])
    return out


def test_channel_and_fsi_model_do_not_import_model():
    for name in ("channel", "fsi_model"):
        assert "model" not in _imports(PKG / f"{name}.py"), name


def test_physics_and_solvers_know_nothing_of_models_files_or_cli():
    for sub in ("physics", "solvers"):
        for f in (PKG / sub).glob("*.py"):
            src = f.read_text()
            for bad in ("from streamer.io", "from ..io", "from ..cli", "from ..model", "from ..observers", "open("):
                assert bad not in src, (f.name, bad)
