"""The package's layers import downwards only: a module imports nothing of a later layer, at its top or inside
a function (README, Layout). Read from the sources with ast, so a lazy import counts as much as a top one."""

import ast
from pathlib import Path

import tankmj

# each layer may import the ones before it; modules of one layer import each other freely
LAYERS = [
    {"errors", "io", "units", "paths", "data", "compilenote", "interrupts", "_quiet_signals", "procs",
     "_numba_ready", "_numba_cache"},
    {"tank"},
    {"liquid"},
    {"vehicle"},
    {"metrics"},
    {"log"},
    {"sim", "warmup"},  # warmup: the slot loop compiled in a worker, called by sim and calling it
    {"fmu", "sweep", "optimize"},
    {"report"},
    {"api", "sweep_cli", "cli", "__main__", "precompile"},  # precompile: runs the program's first uses
]
ROOT = Path(tankmj.__file__).parent


def _layer(parts):
    name = parts[0] if parts else ""
    for i, group in enumerate(LAYERS):
        if name in group:
            return i
    return None


def _imports(path):
    mod = list(path.relative_to(ROOT).with_suffix("").parts)
    package = mod if path.name == "__init__.py" else mod[:-1]
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1] if node.level > 1 else package
                target = base + (node.module.split(".") if node.module else [])
                names = [target + [a.name] for a in node.names] if not node.module else [target]
            elif node.module == "tankmj":  # from tankmj import x
                names = [[a.name] for a in node.names]
            elif node.module and node.module.split(".")[0] == "tankmj":
                names = [node.module.split(".")[1:]]
            else:
                continue
        elif isinstance(node, ast.Import):
            names = [a.name.split(".")[1:] for a in node.names if a.name.split(".")[0] == "tankmj"]
        elif (isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) == "import_module"
              and node.args and isinstance(node.args[0], ast.Constant) and isinstance(node.args[0].value, str)):
            name = node.args[0].value  # importlib.import_module("tankmj.x") / (".x", package)
            if name.startswith("tankmj."):
                names = [name.split(".")[1:]]
            elif name.startswith("."):
                names = [package + name.lstrip(".").split(".")]
            else:
                continue
        else:
            continue
        for target in names:
            yield node.lineno, target


def test_every_top_level_module_has_a_layer():
    names = {p.stem if p.is_file() else p.name for p in ROOT.iterdir()
             if (p.suffix == ".py" or (p.is_dir() and (p / "__init__.py").exists()))}
    names.discard("__init__")
    assert {n for n in names if _layer([n]) is None} == set()


def test_no_import_climbs_a_layer():
    climbs = []
    for path in sorted(ROOT.rglob("*.py")):
        own = list(path.relative_to(ROOT).parts)
        src = _layer([own[0].removesuffix(".py")])
        for line, target in _imports(path):
            dst = _layer(target)
            if target and dst is not None and src is not None and dst > src:
                climbs.append(f"{path.relative_to(ROOT.parent)}:{line} imports tankmj.{'.'.join(target)}")
    assert climbs == []


def test_the_compiled_run_loop_imports_nothing_of_the_sim_around_it():
    """``tankmj/sim/kernel`` (the compiled loop, its state and controllers) is the sim layer's bottom: it imports
    from tank/liquid/vehicle and from itself, never from the runner, build, derive or the other sim modules."""
    up = []
    for path in sorted((ROOT / "sim" / "kernel").rglob("*.py")):
        for line, target in _imports(path):
            if target[:1] == ["sim"] and target[:2] != ["sim", "kernel"]:
                up.append(f"{path.relative_to(ROOT.parent)}:{line} imports tankmj.{'.'.join(target)}")
    assert up == []


def test_the_import_reader_sees_every_form():
    """The reader above counts ``from tankmj import x``, relative imports and ``importlib.import_module``."""
    import tempfile

    src = "from tankmj import report\nfrom ...sim import runner\nimport importlib\nimportlib.import_module('tankmj.cli')\n"
    with tempfile.TemporaryDirectory(dir=ROOT / "tank") as d:
        p = Path(d) / "probe.py"
        p.write_text(src)
        got = [t for _, t in _imports(p)]
    assert ["report"] in got and ["sim"] in got and ["cli"] in got  # the probe is tank/<tmp>/probe.py
