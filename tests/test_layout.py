"""The workspace's layout as its code really has it, read with `ast` (nothing is imported).

- Every package.xml declares what its code imports, no more: non-test code (the package's
  modules and launch files) as exec_depend, test code (test/) as test_depend. Workspace
  and ROS packages by name, third-party modules by their rosdep key, and PyPI-only ones
  (no rosdep key) in a comment pointing to requirements.txt, where they are pinned.
  An import inside `try: ... except ImportError` is optional: it need not be declared.
- Every directory under src/ is a package, and every package has a role (MAY_IMPORT).
- The package DAG of docs/ARCHITECTURE.md holds: a package imports only the packages its
  role allows, in its own code and in its tests, at module level and inside functions;
  the FORBIDDEN pairs stay forbidden, each for its reason.
- A ROS-free package (eco_bag) reaches no ROS runtime module (rclpy, rosidl, ...) through
  any import of its own or of the modules it imports.
- No import cycles between modules of src/: every import counts, those inside functions
  too (an import deferred into a function only hides a circle) and the modules a plugin
  table names as 'module:Class' (the registry imports them); only imports under
  `if TYPE_CHECKING:` do not (they never run).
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
    'asn1tools': 'asn1tools',
    'atheris': 'atheris',
    'cantools': 'cantools',
    'casadi': 'casadi',
    'crccheck': 'crccheck',
    'libsumo': 'libsumo',
    'lz4': 'lz4',
    'mcap': 'mcap',
    'mcap_ros2': 'mcap-ros2-support',
    'pyarrow': 'pyarrow',
    'pycrate_asn1dir': 'pycrate',
    'pycrate_core': 'pycrate',
    'ray': 'ray',
    'rosbags': 'rosbags',
    'sumo': 'eclipse-sumo',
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
# A package under src/ that is not in this table fails with its name (give it a role here).
MAY_IMPORT = {
    'eco_common': set(),
    'eco_bag': {'eco_common'},
    'v2x_bridge': {'eco_common'},
    # the RSU emulator encodes its SPaT with the bridge's codec (one mapping both ways)
    'spat_sim': {'eco_common', 'v2x_bridge'},
    'dbw_can_bridge': {'eco_common'},
    'eco_planner_pkg': {'eco_common'},
    'eco_control_pkg': {'eco_common', 'dbw_can_bridge'},
    'eval_recorder': {'eco_common', 'eco_bag', 'dbw_can_bridge'},
    # eco-replan decodes a bag's raw V2X datagrams again with the bridge's receiver
    'eco_eval': {'eco_common', 'eco_bag', 'eco_planner_pkg', 'eval_recorder', 'v2x_bridge'},
    'eco_bringup': set(PACKAGES) - {'eco_bringup', 'eco_external_planner_example'},
    # a planner outside the bench: it knows the topic contract, nothing of the workspace
    'eco_external_planner_example': set(),
}
# Pairs that stay forbidden even if a row above is widened, each with its reason.
FORBIDDEN = {
    ('eval_recorder', 'eco_control_pkg'): 'the recorder records the tracker, it does not run it',
    ('eval_recorder', 'eco_bringup'): 'the recorder is composed by eco_bringup, not the reverse',
    ('eval_recorder', 'eco_planner_pkg'): 'only the offline evaluation (eco_eval) needs the '
                                          'planner; the nodes must not carry it',
    ('eval_recorder', 'eco_eval'): 'the recorder and replay nodes sit below the evaluation',
    ('eco_eval', 'dbw_can_bridge'): 'the evaluation reads bags; only the nodes speak CAN',
    ('eco_bag', 'dbw_can_bridge'): 'the bag library is ROS-free and knows no CAN',
    ('eco_control_pkg', 'eco_planner_pkg'): 'the tracker follows any plan message; its '
                                            'closed-loop tests with real planners are eco_bringup\'s',
    ('eco_planner_pkg', 'spat_sim'): 'the planner reads /spat documents (eco_common.spat_codec), '
                                     'not the signal generator',
}
# Packages that must run without ROS: none of their modules, nor any module of src/ they
# reach (imports inside functions included), imports a ROS runtime module. Their tests may
# (they compare with rclpy's serialisation).
ROS_FREE = {
    'eco_bag': 'the bag library: bags are read, written, checked and recovered on machines '
               'without a ROS install',
}
ROS_RUNTIME = re.compile(r'^(rclpy|rosidl\w*|rosbag2\w*|rmw\w*)$')

ROS_TYPE = re.compile(r'^([a-z][a-z0-9_]*)/(?:msg|srv|action)/[A-Z]\w*$')
PLUGIN_REF = re.compile(r'^([a-z_]\w*(?:\.[a-z_]\w*)*):[A-Za-z_]\w*(?:\.\w+)*$')
PIP_COMMENT = re.compile(r'^\s*(exec|test)_depend (?:optional )?\(pip, no rosdep key, pinned in '
                         r'requirements[\w-]*\.txt\):\s*(.+?)\s*$', re.S)


@dataclass(frozen=True)
class Import:
    module: str     # absolute dotted name ('' for an unresolved relative import)
    names: tuple    # the names of a `from ... import` (empty for `import x`)
    top_level: bool  # runs when the module is imported (not inside a function)
    line: int
    optional: bool = False  # inside a `try:` that catches ImportError
    type_only: bool = False  # under `if TYPE_CHECKING:` (never runs)


@dataclass
class SourceFile:
    path: Path
    package: str
    test: bool
    module: str | None  # dotted module name for the package's own modules
    imports: list[Import] = field(default_factory=list)
    named_packages: dict[str, int] = field(default_factory=dict)  # {package: line}
    named_types: set[str] = field(default_factory=set)  # message packages named by type
    plugin_refs: dict[str, int] = field(default_factory=dict)  # {'module' in 'module:Class': line}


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

    def type_checking(node) -> bool:
        test = node.test
        return isinstance(test, ast.Name) and test.id == 'TYPE_CHECKING' or \
            isinstance(test, ast.Attribute) and test.attr == 'TYPE_CHECKING'

    def visit(node, top_level, optional, type_only=False):
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.Import):
                out.extend(Import(a.name, (), top_level, child.lineno, optional, type_only)
                           for a in child.names)
            elif isinstance(child, ast.ImportFrom):
                out.append(Import(_resolve(child, module, is_package),
                                  tuple(a.name for a in child.names), top_level, child.lineno,
                                  optional, type_only))
            guarded = optional
            if isinstance(child, ast.Try) and catches_import_error(child):
                for stmt in child.body:
                    visit(ast.Module(body=[stmt], type_ignores=[]), top_level, True, type_only)
                for rest in (*child.handlers, *child.orelse, *child.finalbody):
                    visit(ast.Module(body=[rest], type_ignores=[]), top_level, optional,
                          type_only)
                continue
            if isinstance(child, ast.If) and type_checking(child):
                visit(ast.Module(body=child.body, type_ignores=[]), top_level, optional, True)
                visit(ast.Module(body=child.orelse, type_ignores=[]), top_level, optional,
                      type_only)
                continue
            visit(child, top_level and not isinstance(
                child, ast.FunctionDef | ast.AsyncFunctionDef | ast.Lambda), guarded, type_only)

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
            files.append(parse_source(SourceFile(path, package, test, module), path.read_text()))
    return tuple(files)


def parse_source(src: SourceFile, text: str) -> SourceFile:
    """Fill in what `src` imports and names, from its text."""
    tree = ast.parse(text, str(src.path))
    src.imports = _imports(tree, src.module, src.path.name == '__init__.py')
    # A workspace package named by a string (its share/ directory or executables
    # through the ament index, a node started as a process) is used at run time.
    # A message package named by a type string ('pkg/msg/Type') may be: such a
    # declared dependency is not unused (the recorder loads types by name).
    # A 'package.module:Class' string is a plugin table's entry: its registry imports it.
    for node in ast.walk(tree):
        if not isinstance(node, ast.Constant) or not isinstance(node.value, str):
            continue
        m = ROS_TYPE.match(node.value)
        ref = PLUGIN_REF.match(node.value)
        if m:
            src.named_types.add(m.group(1))
        elif node.value in PACKAGES and node.value != src.package:
            src.named_packages.setdefault(node.value, node.lineno)
        elif ref:  # the graph keeps those that name a module of src/
            src.plugin_refs.setdefault(ref.group(1), node.lineno)
    return src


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


def role_of(package: str) -> set[str]:
    """What `package` may import; a package with no row in MAY_IMPORT fails here, by name."""
    if package not in MAY_IMPORT:
        pytest.fail(f'src/{package} has no role in the package DAG: add a MAY_IMPORT row '
                    f'(tests/test_layout.py) and a row in docs/ARCHITECTURE.md "Package DAG" '
                    f'saying what it may import and why')
    return MAY_IMPORT[package]


def test_every_directory_under_src_is_a_package():
    """colcon skips a directory without package.xml silently, and so would every check here."""
    plain = sorted(d.name for d in SRC.iterdir() if d.is_dir() and not d.name.startswith(('.', '_'))
                   and not (d / 'package.xml').is_file() and not (d / 'COLCON_IGNORE').exists())
    assert not plain, f'directories under src/ without package.xml: {plain}'


def test_the_dag_table_names_every_package():
    stale = sorted(set(MAY_IMPORT) - set(PACKAGES))
    assert not stale, f'MAY_IMPORT names packages that are not under src/: {stale}'
    for package in PACKAGES:
        role_of(package)
    for package in ROS_FREE:
        assert package in PACKAGES, f'ROS_FREE names {package}, which is not under src/'
    for a, b in FORBIDDEN:
        assert {a, b} <= set(PACKAGES), f'FORBIDDEN names {a} -> {b}: not both under src/'


@pytest.mark.parametrize('package', PACKAGES)
def test_package_imports_only_what_its_role_allows(package):
    allowed = role_of(package)
    bad = {dep: where for dep, where in workspace_imports(package).items() if dep not in allowed}
    assert not bad, f'{package} may import {sorted(allowed)}, but imports:\n  ' + \
        '\n  '.join(f'{dep} at {", ".join(where)}' for dep, where in sorted(bad.items()))


@pytest.mark.parametrize('package, forbidden', FORBIDDEN, ids=[f'{a}-not-{b}' for a, b in FORBIDDEN])
def test_forbidden_package_imports(package, forbidden):
    where = workspace_imports(package).get(forbidden, [])
    assert not where, f'{package} imports {forbidden} ({FORBIDDEN[package, forbidden]}) at ' + \
        ', '.join(where)


def ros_imports_reached(package: str, files=None) -> list[str]:
    """Every ROS runtime import that importing any module of `package` can run: in its
    modules and in every module of src/ they reach, inside functions too (TYPE_CHECKING
    imports never run). Each as 'module (file:line) via a -> b -> ...'."""
    files = sources() if files is None else files
    graph = module_graph(files)
    by_module = {s.module: s for s in files if s.module is not None}
    starts = sorted(m for m, s in by_module.items() if s.package == package)
    via = {m: [m] for m in starts}
    todo = list(starts)
    while todo:
        current = todo.pop()
        for nxt in sorted(graph[current]):
            if nxt not in via:
                via[nxt] = via[current] + [nxt]
                todo.append(nxt)
    found = []
    for module, path in sorted(via.items()):
        src = by_module[module]
        for imp in src.imports:
            if imp.module and not imp.type_only and ROS_RUNTIME.match(imp.module.split('.')[0]):
                found.append(f'{imp.module} ({_where(src, imp)}) via {" -> ".join(path)}')
    return found


@pytest.mark.parametrize('package', sorted(ROS_FREE))
def test_ros_free_packages_reach_no_ros_runtime(package):
    assert any(s.package == package and s.module for s in sources()), \
        f'{package} has no modules: nothing was checked'
    found = ros_imports_reached(package)
    assert not found, f'{package} must stay ROS-free ({ROS_FREE[package]}), but imports:\n  ' + \
        '\n  '.join(found)


def module_graph(files=None) -> dict[str, set[str]]:
    """Imports between the modules of src/: at module level, inside functions, and the
    modules a plugin table names; not those under `if TYPE_CHECKING:`."""
    modules = {s.module: s for s in (sources() if files is None else files)
               if s.module is not None}
    graph: dict[str, set[str]] = {m: set() for m in modules}
    for name, src in modules.items():
        imported = [(imp.module, imp.names) for imp in src.imports
                    if imp.module and not imp.type_only]
        imported += [(ref, ()) for ref in src.plugin_refs]
        for module, names in imported:
            targets = [module] + [f'{module}.{n}' for n in names]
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
    assert not cycles, 'import cycles (imports in functions and plugin tables count):\n  ' + \
        '\n  '.join(' -> '.join(cycle_path(graph, c)) for c in cycles)


def test_the_cycle_check_sees_imports_in_functions_and_plugin_tables_not_type_checking():
    """The ECU circle as it was: the core loaded its default profile through an import
    inside __init__, the registry names pacmod3, pacmod3 imported DriveMode from the core.
    profile_api's `if TYPE_CHECKING:` import of the core never runs: no edge."""
    texts = {
        'pkg/ecu.py': ('from pkg.api import Profile\n'
                       'class EcuCore:\n'
                       '    def __init__(self):\n'
                       '        from pkg.profiles import load_profile\n'),
        'pkg/api.py': ('from typing import TYPE_CHECKING\n'
                       'if TYPE_CHECKING:\n'
                       '    from pkg.ecu import EcuCore\n'),
        'pkg/profiles/__init__.py': ('from pkg.api import Profile\n'
                                     "BUILTIN = {'p3': 'pkg.profiles.p3:P3Profile'}\n"),
        'pkg/profiles/p3.py': 'from pkg.ecu import DriveMode\n',
    }

    def graph_of(texts):
        return module_graph([parse_source(SourceFile(
            Path(path), 'pkg', False,
            path.removesuffix('.py').removesuffix('/__init__').replace('/', '.')), text)
            for path, text in texts.items()])

    graph = graph_of(texts)
    assert graph['pkg.api'] == set() and 'pkg.profiles.p3' in graph['pkg.profiles']
    assert find_cycles(graph) == [['pkg.ecu', 'pkg.profiles', 'pkg.profiles.p3']]
    # what opened it: the core is given its profile, DriveMode lives in a lower module
    texts['pkg/ecu.py'] = 'from pkg.api import Profile\n'
    texts['pkg/profiles/p3.py'] = 'from pkg.protocol import DriveMode\n'
    assert find_cycles(graph_of(texts)) == []


def test_the_ros_free_check_follows_imports_into_functions_and_other_packages():
    """A bag module calling a helper of another package that imports rclpy inside a
    function is not ROS-free; the same import under TYPE_CHECKING is."""
    def files_of(helper_text):
        texts = {('bag', 'bag/reader.py'): 'from common.util import helper\n',
                 ('common', 'common/util.py'): helper_text}
        return [parse_source(SourceFile(SRC / pkg / path, pkg, False,
                                        path.removesuffix('.py').replace('/', '.')), text)
                for (pkg, path), text in texts.items()]

    found = ros_imports_reached('bag', files_of('def helper():\n    import rclpy.qos\n'))
    assert found == ['rclpy.qos (src/common/common/util.py:2) via bag.reader -> common.util']
    assert ros_imports_reached('bag', files_of(
        'from typing import TYPE_CHECKING\nif TYPE_CHECKING:\n    import rclpy\n')) == []


def test_a_package_without_a_role_fails_by_name():
    with pytest.raises(pytest.fail.Exception, match='src/eco_new has no role in the package DAG'):
        role_of('eco_new')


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
