"""The library and the commands stay readable: no function (nested ones counted in their parent)
longer than 60 lines in cairl_jax/ or experiments/."""
import ast
import pathlib

ROOT = pathlib.Path(__file__).resolve().parents[1]
MAX_LINES = 60


def long_functions(directory: pathlib.Path, root: pathlib.Path = ROOT, max_lines: int = MAX_LINES) -> list:
    found = []
    for path in sorted(directory.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                lines = node.end_lineno - node.lineno + 1
                if lines > max_lines:
                    found.append(f"{path.relative_to(root)}:{node.lineno} {node.name} ({lines} lines)")
    return found


def test_the_checker_finds_a_long_function(tmp_path):
    (tmp_path / "m.py").write_text("def f():\n" + "    x = 1\n" * 61 + "\n\ndef g():\n    def h():\n        pass\n")
    assert long_functions(tmp_path, tmp_path) == ["m.py:1 f (62 lines)"]


def test_no_function_is_longer_than_60_lines():
    found = long_functions(ROOT / "cairl_jax") + long_functions(ROOT / "experiments")
    assert not found, "split these into named steps:\n" + "\n".join(found)


def test_the_library_names_no_experiments_or_docs_path():
    """cairl_jax/ and envs_mjx/ stand on their own: no comment, docstring or message points into the
    experiments layer or the research record."""
    import re

    pattern = re.compile(r"docs/|experiments[./]")
    found = [f"{p.relative_to(ROOT)}:{i}" for d in ("cairl_jax", "envs_mjx") for p in sorted((ROOT / d).rglob("*.py"))
             for i, line in enumerate(p.read_text().splitlines(), 1) if pattern.search(line)]
    assert not found, "\n".join(found)
