"""The quick suite's list of slow tests (:data:`conftest.SLOW`) names modules and tests that
exist: a renamed test left in the list would fall back into the quick suite unnoticed."""
import ast
from pathlib import Path

TESTS = Path(__file__).resolve().parent


def slow_list():
    tree = ast.parse((TESTS / "conftest.py").read_text())
    for node in tree.body:
        if isinstance(node, ast.Assign) and getattr(node.targets[0], "id", None) == "SLOW":
            return ast.literal_eval(node.value)
    raise AssertionError("tests/conftest.py defines no SLOW")


def test_every_slow_name_is_a_test_of_its_module():
    missing = []
    for module, names in slow_list().items():
        path = TESTS / f"{module}.py"
        if not path.is_file():
            missing.append(f"{module} (no such module)")
            continue
        if names == "*":
            continue
        defined = {f.name for f in ast.walk(ast.parse(path.read_text()))
                   if isinstance(f, ast.FunctionDef)}
        missing += [f"{module}::{n}" for n in names if n not in defined]
    assert missing == []
