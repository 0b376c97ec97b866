"""DVC tells the truth: every library module a stage's notebook imports, directly or through the
library, is among that stage's dependencies, so changing it makes `dvc status` name the stage."""

import ast
import json
import re
from pathlib import Path

import pytest

from otofrl_lib import pipeline

ROOT = Path(__file__).resolve().parents[1]
STAGES = pipeline.stages(ROOT)  # foreach groups resolved, as DVC runs them


def imported_modules(source: str, package: str = "") -> set[str]:
    """The otofrl_lib modules ``source`` imports (``package``: the importing module's, for relative imports)."""
    found = set()
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.Import):
            found |= {alias.name for alias in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                base = ".".join(package.split(".")[: len(package.split(".")) - node.level + 1] + [base]).strip(".")
            found.add(base)
            found |= {f"{base}.{alias.name}" for alias in node.names}  # `from pkg import module`
    return {name for name in found if name.split(".")[0] == "otofrl_lib" and module_file(name)}


def module_file(name: str) -> Path | None:
    path = ROOT / Path(*name.split("."))
    for candidate in (path.with_suffix(".py"), path / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def closure(modules: set[str]) -> set[Path]:
    """Every library file ``modules`` import, transitively (packages' ``__init__`` included)."""
    files, todo = set(), list(modules)
    while todo:
        name = todo.pop()
        path = module_file(name)
        if path in files:
            continue
        files.add(path)
        package = name if path.name == "__init__.py" else name.rpartition(".")[0]
        todo += imported_modules(path.read_text(), package)
        if "." in name:
            todo.append(name.rpartition(".")[0])  # importing a.b runs a/__init__.py
    return files


def notebook_imports(path: Path) -> set[str]:
    cells = json.loads(path.read_text())["cells"]
    return set().union(*(imported_modules("".join(c["source"])) for c in cells if c["cell_type"] == "code"))


NOTEBOOK_STAGES = {name: stage for name, stage in STAGES.items() if re.search(r"notebooks/\S+\.ipynb", stage["cmd"])}


@pytest.mark.parametrize("name", list(NOTEBOOK_STAGES))
def test_each_stage_depends_on_every_library_file_its_notebook_runs(name):
    stage = NOTEBOOK_STAGES[name]
    notebook = ROOT / re.search(r"notebooks/\S+\.ipynb", stage["cmd"]).group(0)
    deps = [ROOT / dep for dep in stage["deps"]]
    missing = sorted(
        str(f.relative_to(ROOT))
        for f in closure(notebook_imports(notebook))
        if not any(f == dep or dep in f.parents for dep in deps)
    )
    assert not missing, (
        f"stage {name!r} of dvc.yaml runs {notebook.name}, which imports {missing}: add them to its deps"
    )


MODULE_STAGES = {name: stage for name, stage in STAGES.items() if re.search(r"python -m (otofrl_lib\S*)", stage["cmd"])}


@pytest.mark.parametrize("name", list(MODULE_STAGES))
def test_each_command_stage_depends_on_every_library_file_its_module_runs(name):
    stage = MODULE_STAGES[name]
    module = re.search(r"python -m (otofrl_lib\S*)", stage["cmd"]).group(1)
    deps = [ROOT / dep for dep in stage["deps"]]
    missing = sorted(
        str(f.relative_to(ROOT)) for f in closure({module}) if not any(f == dep or dep in f.parents for dep in deps)
    )
    assert not missing, f"stage {name!r} of dvc.yaml runs {module}, which imports {missing}: add them to its deps"


def test_the_import_walk_finds_what_a_notebook_reaches_through_the_library():
    reached = {str(f.relative_to(ROOT)) for f in closure({"otofrl_lib.methods"})}
    assert {
        "otofrl_lib/train/ppo.py",
        "otofrl_lib/data/dataset.py",
        "otofrl_lib/sim/crowd.py",
        "otofrl_lib/config.py",
        "otofrl_lib/replay.py",
    } <= reached


# Where one algorithm's module builds on another's: ODT's and OTOFRL's online phases on the offline DT, ODT's
# on OTOFRL's online loop, ODT's network on the DT's; and the networks each trainer trains. Nothing else may
# import a sibling algorithm's module.
BUILDS_ON = {
    "models/odt.py": {"models/dt.py"},
    "train/offline.py": {"models/dt.py", "models/rtgp.py"},
    "train/online.py": {"train/offline.py", "models/dt.py", "models/rtgp.py"},
    "train/odt.py": {"train/online.py", "models/odt.py", "models/dt.py"},
    "train/offline_to_online.py": {"train/iql.py", "train/td3_bc.py", "train/rlpd.py"},
    "train/iql.py": {"models/iql.py"},
    "train/bc.py": {"models/bc.py"},
    "train/value_rl.py": {"models/sarl.py", "models/lstm_rl.py"},
    "train/ppo.py": {"models/dsrnn.py"},
}
ALGORITHMS = {
    "bc",
    "cql",
    "dsrnn",
    "dt",
    "iql",
    "lstm_rl",
    "odt",
    "offline",
    "offline_to_online",
    "online",
    "ppo",
    "rlpd",
    "rtgp",
    "sarl",
    "td3_bc",
    "value_rl",
}


def test_an_algorithm_borrows_no_helper_from_a_sibling_algorithms_module():
    borrowed = []
    for folder in ("models", "train"):
        for path in sorted((ROOT / "otofrl_lib" / folder).glob("*.py")):
            importer = f"{folder}/{path.name}"
            for name in imported_modules(path.read_text(), f"otofrl_lib.{folder}"):
                target = module_file(name)
                imported = f"{target.parent.name}/{target.name}"
                sibling = target.parent.name in ("models", "train") and target.stem in ALGORITHMS
                if sibling and imported != importer and imported not in BUILDS_ON.get(importer, set()):
                    borrowed.append((importer, imported))
    assert not borrowed, f"imports of a sibling algorithm's module (move the shared code to a neutral one): {borrowed}"
