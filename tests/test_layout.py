"""The workspace's layout as its code really has it, read with `ast` (nothing is imported).

- Every package.xml declares what its code imports, no more: non-test code (the package's
  modules and launch files) as exec_depend, test code (test/) as test_depend. Workspace
  and ROS packages by name, third-party modules by their rosdep key, and PyPI-only ones
  (no rosdep key) in a comment pointing to requirements.txt, where they are pinned.
  An import inside `try: ... except ImportError` is optional: it need not be declared.
- The package DAG of docs/ARCHITECTURE.md holds: a package imports only the packages its
  role allows, in its own code and in its tests.
- No import cycles between modules of src/ (module-level imports: what runs on import).
- One card-to-parameters path: one `set_path`, and no lockstep_card module.
"""
from __future__ import annotations

import ast
import re
import sys
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / 'src'
PACKAGES = sorted(p.parent.name for p in SRC.glob('*/package.xml'))

# Third-party import name -> rosdep key. Keys checked against rosdep/python.yaml of
# ros/rosdistro (the system-package keys; the *-pip keys would install unpinned).
ROSDEP_KEYS = {
    'can': 'python3-can',
    'hypothesis': 'python3-hypothesis',
    'matplotlib': 'python3-matplotlib',
    'msgpack': 'python3-msgpack',
    'numpy': 'python3-numpy',
    'pytest': 'python3-pytest',
    'rich': 'python3-rich',
    'scipy': 'python3-scipy',
    'yaml': 'python3-yaml',
}
# Third-party import name -> its requirements.txt name, for those with no rosdep key.
PIP_ONLY = {
    'cantools': 'cantools',
    'casadi': 'casadi',
    'crccheck': 'crccheck',
    'lz4': 'lz4',
    'mcap': 'mcap',
    'mcap_ros2': 'mcap-ros2-support',
    'pyarrow': 'pyarrow',
    'ray': 'ray',
    'rosbags': 'rosbags',
    'zstandard': 'zstandard',
}
# Declared although no code imports them: the library that needs them loads them.
RUNTIME_ONLY = {
    'python3-msgpack': 'python-can serialises udp_multicast frames with it',
}
# ROS packages imported by the code that the PyPI wheels of the venv do not install (the
# launch file imports them inside its functions; a full ROS install has them).
ROS_NOT_IN_VENV = {'launch', 'launch_ros', 'launch_pytest'}
# Test helpers of the workspace itself (conftest.py puts tools/ on sys.path).
WORKSPACE_TOOLS = {'eco_isolation', 'eco_ros2'}

# The package DAG (docs/ARCHITECTURE.md, "Package DAG"): what each package may import.
MAY_IMPORT = {
    'eco_common': set(),
    'spat_sim': {'eco_common'},
    'dbw_can_bridge': {'eco_common'},
    'eco_planner_pkg': {'eco_common'},
    'eco_control_pkg': {'eco_common', 'dbw_can_bridge'},
    'eval_recorder': {'eco_common', 'dbw_can_bridge', 'eco_planner_pkg'},
    'eco_bringup': set(PACKAGES) - {'eco_bringup'},
}
# The acceptance pairs of issue 11, named on their own so a failure reads as the issue.
FORBIDDEN = [('eval_recorder', 'eco_control_pkg'), ('eval_recorder', 'eco_bringup'),
             ('eco_control_pkg', 'eco_planner_pkg'), ('eco_planner_pkg', 'spat_sim')]

ROS_TYPE = re.compile(r'^([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z]\w*$')
PIP_COMMENT = re.compile(r'^\s*(exec|test)_depend (?:optional )?\(pip, no rosdep key, pinned in '
                         r'requirements[\w-]*\.txt\):\s*(.+?)\s*$', re.S)


@dataclass(frozen=True)
class Import:
    module: str     # absolute dotted name ('' for an unresolved relative import)
    names: tuple    # the names of a `from ... import` (empty for `import x`)
    top_level: bool  # runs when the module is imported (not inside a function)
    line: int
    optional: bool = False  # inside a `try:` that catches ImportError


@dataclass
class SourceFile:
    path: Path
    package: str
    test: bool
    module: str | None  # dotted module name for the package's own modules
    imports: list[Import] = field(default_factory=list)
    named_packages: dict[str, int] = field(default_factory=dict)  # {package: line}
    named_types: set[str] = field(default_factory=set)  # message packages named by type


def _module_name(path: Path, package: str) -> str | None:
    rel = path.relative_to(SRC / package)
    if rel.parts[0] != package:
        return None
    parts = list(rel.with_suffix('').parts)
    if parts[-1] == '__init__':
        parts.pop()
    return '.'.join(parts)


def _resolve(node: ast.ImportFrom, module: str | None, is_package: bool) -> str:
    if node.level == 0:
        return node.module or ''
    if module is None:
        return ''
    base = module.split('.')
    if not is_package:
        base = base[:-1]
    base = base[:len(base) - (node.level - 1)] if node.level > 1 else base
    return '.'.join(base + ([node.module] if node.module else []))


def _imports(tree: ast.AST, module: str | None, is_package: bool) -> list[Import]:
    out: list[Import] = []

    def catches_import_error(node) -> bool:
        names = set()
        for handler in node.handlers:
            kinds = handler.type.elts if isinstance(handler.type, ast.Tuple) else [handler.type]
            names |= {k.id for k in kinds if isinstance(k, ast.Name)}
        return bool(names & {'ImportError', 'ModuleNotFoundError'})

    def visit(node, top_level, optional):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                out.extend(Import(a.name, (), top_level, child.lineno, optional)
                           for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                out.append(Import(_resolve(child, module, is_package),
                                  tuple(a.name for a in child.names), top_level, child.lineno,
                                  optional))
            guarded = optional
            if isinstance(child, ast.Try) and catches_import_error(child):
                for stmt in child.body:
                    visit(ast.Module(body=[stmt], type_ignores=[]), top_level, True)
                for rest in (*child.handlers, *child.orelse, *child.finalbody):
                    visit(ast.Module(body=[rest], type_ignores=[]), top_level, optional)
                continue
            visit(child, top_level and not isinstance(
                child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda), guarded)

    visit(tree, True, False)
    return out


@cache
def sources() -> tuple[SourceFile, ...]:
    files = []
    for package in PACKAGES:
        root = SRC / package
        candidates = [(p, False) for p in (root / package).rglob('*.py')]
        candidates += [(p, False) for p in (root / 'launch').glob('*.py')]
        candidates += [(p, True) for p in (root / 'test').rglob('*.py')]
        for path, test in candidates:
            if '__pycache__' in path.parts:
                continue
            module = None if test else _module_name(path, package)
            src = SourceFile(path, package, test, module)
            tree = ast.parse(path.read_text(), str(path))
            src.imports = _imports(tree, module, path.name == '__init__.py')
            # A workspace package named by a string (its share/ directory or executables
            # through the ament index, a node started as a process) is used at run time.
            # A message package named by a type string ('pkg/msg/Type') may be: such a
            # declared dependency is not unused (the recorder loads types by name).
            for node in ast.walk(tree):
                if not isinstance(node, ast.Constant) or not isinstance(node.value, str):
                    continue
                m = ROS_TYPE.match(node.value)
                if m:
                    src.named_types.add(m.group(1))
                elif node.value in PACKAGES and node.value != package:
                    src.named_packages.setdefault(node.value, node.lineno)
            files.append(src)
    return tuple(files)


def _where(src: SourceFile, imp: Import) -> str:
    return f'{src.path.relative_to(ROOT)}:{imp.line}'


# --- package.xml against the imports ---------------------------------------------------

@cache
def ros_packages() -> frozenset[str]:
    from ament_index_python.packages import get_packages_with_prefixes
    return frozenset(get_packages_with_prefixes())


def requirement_pins() -> dict[str, str]:
    pins = {}
    lines = [ln for req in sorted(ROOT.glob('requirements*.txt'))
             for ln in req.read_text().splitlines()]
    for line in lines:
        m = re.match(r'^([A-Za-z0-9][A-Za-z0-9._-]*)(?:\[[^\]]*\])?==([^\s;]+)', line)
        if m:
            pins[m.group(1).lower()] = m.group(2)
    return pins


def dependency_of(top: str, package: str) -> tuple[str, str] | None:
    """('key', rosdep or package name) or ('pip', requirement name); None if none needed."""
    if top in sys.stdlib_module_names or top == package or top in WORKSPACE_TOOLS \
            or top == '__future__':
        return None
    if top in ROSDEP_KEYS:
        return 'key', ROSDEP_KEYS[top]
    if top in PIP_ONLY:
        return 'pip', PIP_ONLY[top]
    if top in PACKAGES or top in ROS_NOT_IN_VENV or top in ros_packages():
        return 'key', top
    raise AssertionError(f'{top}: neither the standard library, a workspace or ROS package, '
                         'nor in the ROSDEP_KEYS / PIP_ONLY table of this test')


@dataclass
class Manifest:
    exec_keys: set[str]
    test_keys: set[str]
    exec_pip: set[str]
    test_pip: set[str]
    pip_comments: int


def read_manifest(package: str) -> Manifest:
    parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
    root = ET.parse(SRC / package / 'package.xml', parser).getroot()
    both = {e.text.strip() for e in root.iter('depend')}
    man = Manifest({e.text.strip() for e in root.iter('exec_depend')} | both,
                   {e.text.strip() for e in root.iter('test_depend')} | both, set(), set(), 0)
    for node in root.iter():
        if node.tag is not ET.Comment or 'requirements.txt' not in (node.text or ''):
            continue
        m = PIP_COMMENT.match(node.text)
        assert m, (f'{package}/package.xml: a requirements.txt comment must read '
                   f'"exec_depend|test_depend (pip, no rosdep key, pinned in '
                   f'requirements.txt): name name ...", not {node.text!r}')
        (man.exec_pip if m.group(1) == 'exec' else man.test_pip).update(
            n.strip(',') for n in m.group(2).split())
        man.pip_comments += 1
    return man


def needed(package: str) -> tuple[dict, dict]:
    """{dependency: first place it is imported} for the non-test code and the test code."""
    exec_needs: dict[tuple, str] = {}
    test_needs: dict[tuple, str] = {}
    for src in sources():
        if src.package != package:
            continue
        for imp in src.imports:
            if not imp.module:
                continue
            dep = dependency_of(imp.module.split('.')[0], package)
            if dep is not None:
                place = _where(src, imp) + (' (optional)' if imp.optional else '')
                needs = test_needs if src.test else exec_needs
                if needs.get(dep, '(optional)').endswith('(optional)'):
                    needs[dep] = place  # a required import wins over an optional one
        for name, line in src.named_packages.items():
            if not src.test:  # tests name other packages' files without needing them
                exec_needs.setdefault(('key', name), f'{src.path.relative_to(ROOT)}:{line} (named)')
    return exec_needs, test_needs


@pytest.mark.parametrize('package', PACKAGES)
def test_package_xml_declares_what_the_code_imports(package):
    man = read_manifest(package)
    exec_needs, test_needs = needed(package)
    declared = {('key', k): 'exec_depend' for k in man.exec_keys}
    declared |= {('pip', k): 'exec_depend' for k in man.exec_pip}
    declared_test = {('key', k) for k in man.test_keys} | {('pip', k) for k in man.test_pip}
    problems = []
    for dep, where in sorted(exec_needs.items()):
        if dep not in declared and not where.endswith('(optional)'):
            problems.append(f'undeclared exec dependency {dep[1]} ({dep[0]}), imported at {where}')
    for dep, where in sorted(test_needs.items()):
        if dep not in declared and dep not in declared_test and not where.endswith('(optional)'):
            problems.append(f'undeclared test dependency {dep[1]} ({dep[0]}), imported at {where}')
    typed = {name for s in sources() if s.package == package and not s.test
             for name in s.named_types}
    for dep in sorted(declared):
        if dep not in exec_needs and dep[1] not in RUNTIME_ONLY and dep[1] not in typed:
            problems.append(f'unused exec dependency {dep[1]} ({dep[0]}): no non-test import')
    for dep in sorted(declared_test):
        if dep in declared:
            problems.append(f'{dep[1]} is both exec_depend and test_depend: exec is enough')
        elif dep not in test_needs:
            problems.append(f'unused test dependency {dep[1]} ({dep[0]}): no test imports it')
    pins = requirement_pins()
    for name in sorted(man.exec_pip | man.test_pip):
        if name.lower() not in pins:
            problems.append(f'{name} is named for requirements*.txt but not pinned there')
    assert not problems, f'{package}/package.xml:\n  ' + '\n  '.join(problems)


def test_every_rosdep_table_entry_is_a_declared_form():
    """The table's own sanity: rosdep keys are python3-*, pip names are pinned."""
    assert all(key.startswith('python3-') for key in ROSDEP_KEYS.values())
    assert not set(ROSDEP_KEYS) & set(PIP_ONLY)


# --- the package DAG ------------------------------------------------------------------

def workspace_imports(package: str) -> dict[str, list[str]]:
    """{workspace package imported: [where]} over all of a package's code, tests included."""
    out: dict[str, list[str]] = {}
    for src in sources():
        if src.package != package:
            continue
        for imp in src.imports:
            top = imp.module.split('.')[0]
            if top in PACKAGES and top != package:
                out.setdefault(top, []).append(_where(src, imp))
    return out


def test_the_dag_table_names_every_package():
    assert set(MAY_IMPORT) == set(PACKAGES)


@pytest.mark.parametrize('package', PACKAGES)
def test_package_imports_only_what_its_role_allows(package):
    bad = {dep: where for dep, where in workspace_imports(package).items()
           if dep not in MAY_IMPORT[package]}
    assert not bad, f'{package} may import {sorted(MAY_IMPORT[package])}, but imports:\n  ' + \
        '\n  '.join(f'{dep} at {", ".join(where)}' for dep, where in sorted(bad.items()))


@pytest.mark.parametrize('package, forbidden', FORBIDDEN, ids=[f'{a}-not-{b}' for a, b in FORBIDDEN])
def test_acceptance_import_graph(package, forbidden):
    where = workspace_imports(package).get(forbidden, [])
    assert not where, f'{package} imports {forbidden} at ' + ', '.join(where)


def module_graph() -> dict[str, set[str]]:
    """Module-level imports between the modules of src/ (what runs on import)."""
    modules = {s.module: s for s in sources() if s.module is not None}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, src in modules.items():
        for imp in src.imports:
            if not imp.top_level or not imp.module:
                continue
            targets = [imp.module] + [f'{imp.module}.{n}' for n in imp.names]
            for target in targets:
                # importing a.b.c runs a and a.b first
                parts = target.split('.')
                for k in range(1, len(parts) + 1):
                    prefix = '.'.join(parts[:k])
                    if prefix in modules and prefix != name:
                        graph[name].add(prefix)
    return graph


def find_cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on_stack: set[str] = set()
    out: list[list[str]] = []
    counter = [0]

    def strong(v):
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on_stack.add(v)
        for w in sorted(graph[v]):
            if w not in index:
                strong(w)
                low[v] = min(low[v], low[w])
            elif w in on_stack:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on_stack.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                out.append(sorted(comp))

    for v in sorted(graph):
        if v not in index:
            strong(v)
    return out


def cycle_path(graph: dict[str, set[str]], component: list[str]) -> list[str]:
    """One concrete cycle inside a strongly connected component, for the message."""
    members = set(component)
    start = component[0]
    path, seen = [start], {start}
    while True:
        nxt = sorted(graph[path[-1]] & members)
        back = [n for n in nxt if n == start]
        if back and len(path) > 1:
            return path + [start]
        step = next((n for n in nxt if n not in seen), None)
        if step is None:  # close the loop through any visited member
            step = nxt[0]
            return path[path.index(step):] + [step]
        path.append(step)
        seen.add(step)


def test_find_cycles_finds_a_cycle():
    graph = {'a': {'b'}, 'b': {'c'}, 'c': {'a'}, 'd': {'a'}}
    assert find_cycles(graph) == [['a', 'b', 'c']]
    assert cycle_path(graph, ['a', 'b', 'c']) == ['a', 'b', 'c', 'a']
    assert find_cycles({'a': {'b'}, 'b': set()}) == []


def test_no_import_cycles_between_modules():
    graph = module_graph()
    assert len(graph) > 50  # the walk found the packages' modules
    cycles = find_cycles(graph)
    assert not cycles, 'import cycles (module-level imports):\n  ' + '\n  '.join(
        ' -> '.join(cycle_path(graph, c)) for c in cycles)


def test_import_reader_sees_function_level_and_relative_imports():
    tree = ast.parse('import a.b\nfrom . import c\ndef f():\n    from x.y import z\n')
    got = _imports(tree, 'pkg.mod', False)
    assert got == [Import('a.b', (), True, 1), Import('pkg', ('c',), True, 2),
                   Import('x.y', ('z',), False, 4)]


# --- one card-to-parameters path -------------------------------------------------------

def test_exactly_one_set_path_in_src():
    defs = [f'{s.path.relative_to(ROOT)}:{n.lineno}' for s in sources()
            for n in ast.walk(ast.parse(s.path.read_text()))
            if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef) and n.name == 'set_path']
    assert len(defs) == 1, defs


def test_no_lockstep_card_module():
    assert not [s.path for s in sources() if s.path.stem == 'lockstep_card']
