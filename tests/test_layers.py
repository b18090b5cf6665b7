"""The layers do not tangle (docs/architecture.md): acting code imports no trainer.

``policies``, ``quality``, ``system``, ``evaluation``, the tasks and the simulator load and run
frozen modules through :mod:`warpcatch.nets`; none of them imports :mod:`warpcatch.learn`, not at
the top of a file nor inside a function (checked on the source's import statements), and
importing them loads no training module (checked in a fresh interpreter).
"""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

PKG = Path(__file__).resolve().parents[1] / "warpcatch"
ACTING = ["policies.py", "quality.py", "states.py", "system", "evaluation", "tasks", "sim", "nets", "assets"]


def _imports(path: Path) -> list[str]:
    names = []
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
            names += [f"{node.module}.{a.name}" for a in node.names]
    return names


def test_acting_code_imports_no_trainer():
    bad = []
    for entry in ACTING:
        p = PKG / entry
        for f in sorted([p] if p.is_file() else p.rglob("*.py")):
            bad += [f"{f.relative_to(PKG)}: {n}" for n in _imports(f)
                    if n == "warpcatch.learn" or n.startswith("warpcatch.learn.")]
    assert bad == [], bad


def test_importing_the_acting_modules_loads_no_training_module():
    code = ("import sys\nimport warpcatch.policies, warpcatch.quality, warpcatch.nets.predictor, "
            "warpcatch.system.controller, warpcatch.system.targets, warpcatch.evaluation.table1, "
            "warpcatch.tasks.catch, warpcatch.tasks.gate\n"
            "print(sorted(m for m in sys.modules if m.startswith('warpcatch.learn')))")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300,
                       cwd=PKG.parent)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout
