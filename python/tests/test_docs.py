"""The docstrings' examples run as written, and every public name is documented."""

import doctest

import tremorplan as tp


def test_docstring_examples():
    import tremorplan._plan
    import tremorplan.cohort

    for module, at_least in ((tp, 10), (tremorplan._plan, 8), (tremorplan.cohort, 4)):
        result = doctest.testmod(module, optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
        assert result.failed == 0, module.__name__
        assert result.attempted >= at_least, module.__name__


def test_every_public_name_is_documented():
    for name in tp.__all__:
        obj = getattr(tp, name)
        if callable(obj) or isinstance(obj, type):
            assert (obj.__doc__ or "").strip(), name
    for name in ("load", "new_patient", "posture", "export", "name", "postures", "posture_names"):
        assert (getattr(tp.Model, name).__doc__ or "").strip(), name
    for cls, names in (
        (tp.Spec, ("load", "from_toml", "from_dict", "to_dict", "text", "files", "device_names", "fully_given")),
        (tp.Plan, ("to_json", "write", "devices", "variables", "reductions", "before_after", "flags", "tremor")),
        (tp.Population, ("to_json", "write", "summary", "outcomes")),
    ):
        for name in names:
            assert (getattr(cls, name).__doc__ or "").strip(), f"{cls.__name__}.{name}"
    import tremorplan.cohort

    for name in ("run", "run_patient", "synthetic_patients"):
        assert (getattr(tremorplan.cohort, name).__doc__ or "").strip(), name


def test_the_stubs_parse_and_name_every_public_name():
    import ast
    from pathlib import Path

    stub = Path(__file__).resolve().parents[1] / "tremorplan" / "__init__.pyi"
    tree = ast.parse(stub.read_text())
    names = set()
    for node in tree.body:
        if isinstance(node, (ast.FunctionDef, ast.ClassDef)):
            names.add(node.name)
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            names.add(node.target.id)
    assert set(tp.__all__) <= names, set(tp.__all__) - names
