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


def import_cycle(package: pathlib.Path) -> list:
    """A cycle in the imports between the modules of `package` (at any depth in a module), [] if none."""
    import graphlib

    modules = {p.stem for p in package.glob("*.py")}
    graph = {m: set() for m in modules}
    for m in modules:
        for node in ast.walk(ast.parse((package / f"{m}.py").read_text())):
            if isinstance(node, ast.ImportFrom) and node.module == package.name:
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(package.name + "."):
                names = [node.module.split(".")[1]]
            elif isinstance(node, ast.Import):
                names = [a.name.split(".")[1] for a in node.names if a.name.startswith(package.name + ".")]
            else:
                continue
            graph[m] |= {n for n in names if n in modules and n != m}
    try:
        graphlib.TopologicalSorter(graph).prepare()
    except graphlib.CycleError as e:
        return e.args[1]
    return []


def test_the_cycle_checker_finds_a_circle(tmp_path):
    pkg = tmp_path / "experiments"
    pkg.mkdir()
    (pkg / "a.py").write_text("from experiments import b\n")
    (pkg / "b.py").write_text("def f():\n    from experiments.c import g\n")
    (pkg / "c.py").write_text("import experiments.a\n")
    assert sorted(set(import_cycle(pkg))) == ["a", "b", "c"]


def test_no_import_circle_in_experiments():
    assert import_cycle(ROOT / "experiments") == []


def undocumented(path: pathlib.Path) -> list:
    """Public module-level functions and classes of `path`, and public methods of its public classes,
    without a docstring (nested helpers are private to their parent)."""
    found = []
    for node in ast.parse(path.read_text(), str(path)).body:
        if not isinstance(node, (ast.FunctionDef, ast.ClassDef)) or node.name.startswith("_"):
            continue
        if ast.get_docstring(node) is None:
            found.append(f"{path.name}:{node.lineno} {node.name}")
        if isinstance(node, ast.ClassDef):
            found += [f"{path.name}:{m.lineno} {node.name}.{m.name}" for m in node.body
                      if isinstance(m, ast.FunctionDef) and not m.name.startswith("_") and ast.get_docstring(m) is None]
    return found


def test_the_docstring_checker_finds_an_undocumented_name(tmp_path):
    (tmp_path / "m.py").write_text('def f():\n    pass\n\n\ndef _g():\n    pass\n\n\nclass C:\n    """C."""\n\n'
                                   '    def m(self):\n        pass\n')
    assert undocumented(tmp_path / "m.py") == ["m.py:1 f", "m.py:12 C.m"]


def test_every_public_name_of_the_method_api_has_a_docstring():
    files = sorted((ROOT / "cairl_jax" / "estimators").glob("*.py")) + [
        ROOT / "cairl_jax" / name for name in ("methods.py", "losses.py", "reward_io.py")]
    found = [x for path in files for x in undocumented(path)]
    assert not found, "document these (formula and shapes):\n" + "\n".join(found)


def test_the_method_examples_are_short_and_use_public_names_only():
    """Each example of a new method is under 30 lines and reaches no private name of the library."""
    for name in ("lsgail", "log_odds_gail", "wasserstein_critic", "cairl_least_squares_potential",
                 "cairl_potential_penalty"):
        path = ROOT / "examples" / f"{name}.py"
        lines = path.read_text().splitlines()
        assert len(lines) < 30, f"{path.name}: {len(lines)} lines"
    for path in sorted((ROOT / "examples").glob("*.py")):
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            names = ([a.name for a in node.names] if isinstance(node, ast.ImportFrom) and
                     (node.module or "").startswith("cairl_jax") else
                     [node.attr] if isinstance(node, ast.Attribute) else [])
            private = [n for n in names if n.startswith("_") and not n.startswith("__") and n != "_replace"]
            assert not private, f"{path.name}:{node.lineno} uses {private}"


def test_the_experiments_layer_is_at_most_35_percent_of_the_code():
    """The commands stay a thin layer over the library: experiments/ holds at most 35% of the non-test
    Python lines (cairl_jax, envs_mjx, experiments, examples, docs' scripts)."""
    lines = {d: sum(len(p.read_text().splitlines()) for p in (ROOT / d).rglob("*.py"))
             for d in ("cairl_jax", "envs_mjx", "experiments", "examples", "docs")}
    share = lines["experiments"] / sum(lines.values())
    assert share <= 0.35, f"experiments/ is {share:.1%} of {sum(lines.values())} lines: {lines}"
