"""``import gaitsearch`` is lazy: the public names are imported on first use (gaitsearch/__init__),
the full model only when a script touches it.  (Its time against the dependencies' is measured
by benchmarks/bench_import.py, not here.)"""
import ast
import subprocess
import sys
from pathlib import Path

import gaitsearch as gs

INIT = Path(gs.__file__)


def _run(code):
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          check=True).stdout.split()


def test_import_loads_no_submodule():
    loaded = _run("import sys, gaitsearch; print(' '.join(m for m in sys.modules "
                  "if m.startswith(('gaitsearch.', 'scipy', 'pandas', 'numba'))))")
    assert sorted(loaded) == ["gaitsearch._lazy", "gaitsearch._version"]


def test_the_core_names_do_not_import_the_full_model():
    loaded = _run("import sys, gaitsearch as gs; gs.Basis; gs.evaluate; gs.optimize; "
                  "gs.continuum_optimum; print('gaitsearch.full_model' in sys.modules, "
                  "'scipy.optimize' in sys.modules)")
    assert loaded == ["False", "False"]


def test_every_public_name_resolves_to_its_definition():
    for name in gs.__all__:
        value = getattr(gs, name)
        assert value is not None
        assert name in dir(gs)
    assert gs.full_model.mean_velocity is sys.modules["gaitsearch.full_model"].mean_velocity
    assert gs.waves is sys.modules["gaitsearch.controls.waves"]
    try:
        gs.no_such_name
    except AttributeError as e:
        assert "no_such_name" in str(e)
    else:
        raise AssertionError("an unknown name must raise AttributeError")


def test_the_lazy_table_matches_the_type_checking_imports():
    """The TYPE_CHECKING block (read by type checkers and tests/test_layers.py) names the same
    modules and names as the table __getattr__ reads."""
    tree = ast.parse(INIT.read_text())
    block = next(n for n in ast.walk(tree) if isinstance(n, ast.If)
                 and getattr(n.test, "id", None) == "TYPE_CHECKING")
    seen = {}
    for node in block.body:
        for a in node.names:
            seen[a.name] = node.module if node.module != "gaitsearch" else f"gaitsearch.{a.name}"
    table = {**gs._ATTRIBUTES, **gs._MODULES}
    assert {k: v for k, v in table.items() if k not in gs._MODULES} == \
        {k: v for k, v in seen.items() if k not in gs._MODULES}
    for name, module in gs._MODULES.items():
        assert module in (seen[name], f"{seen[name]}.{name}")
    assert set(table) == set(gs.__all__)


def test_submodules_are_attributes_of_their_packages_on_first_use():
    """``gs.weak.evaluation``, ``gs.controls.basis``: what an eager __init__ made attributes."""
    out = _run("import gaitsearch as gs; print(gs.weak.evaluation.__name__, "
               "gs.controls.basis.__name__, gs.weak.segment.basis.__name__)")
    assert out == ["gaitsearch.weak.evaluation", "gaitsearch.controls.basis",
                   "gaitsearch.weak.segment.basis"]
    try:
        gs.weak.no_such_module
    except AttributeError as e:
        assert "no_such_module" in str(e)
    else:
        raise AssertionError("an unknown submodule must raise AttributeError")
