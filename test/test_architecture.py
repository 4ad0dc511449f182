"""
The layer rules of docs/design.md, read from the code's own imports.

Every ``import`` of every module (also those inside functions) is resolved to an absolute
module name and checked against what its layer may import; the packages must form an
acyclic graph; no source file may exceed 500 lines.
"""

import ast
import os
import sys

import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
STDLIB = set(sys.stdlib_module_names)
MESSAGES = {'builtin_interfaces', 'diagnostic_msgs', 'rcl_interfaces', 'rosgraph_msgs',
            'sensor_msgs', 'std_msgs'}
ROS = {'rclpy'} | MESSAGES

#: layer -> (allowed third-party top-level packages, allowed rlses layers)
RULES = {
    'rlses_ros.core': ({'numpy', 'yaml'}, {'rlses_ros.core'}),
    'rlses_ros.records': ({'numpy', 'mcap', 'mcap_ros2'}, {'rlses_ros.core', 'rlses_ros.records'}),
    'rlses_ros.analysis': ({'numpy', 'matplotlib'},
                           {'rlses_ros.core', 'rlses_ros.records', 'rlses_ros.analysis'}),
    'rlses_ros.nodes': ({'numpy', 'yaml'} | ROS,
                        {'rlses_ros.core', 'rlses_ros.records', 'rlses_ros.nodes'}),
    'rlses_ros.tools': (None, {'rlses_ros'}),
    'plant_sim_nodes': ({'numpy'} | ROS,
                        {'rlses_ros.core', 'rlses_ros.nodes', 'plant_sim_nodes'}),
}
#: imports allowed in one module only (recording serialises with rclpy)
EXCEPTIONS = {('rlses_ros.records.cdr', 'rclpy')}


def sources(*folders):
    """Yield (module name, path) of every .py file under the folders."""
    for folder in folders:
        for base, _, files in os.walk(os.path.join(ROOT, folder)):
            for name in sorted(files):
                if name.endswith('.py'):
                    path = os.path.join(base, name)
                    rel = os.path.relpath(path, ROOT)[:-3].replace(os.sep, '.')
                    yield rel[:-len('.__init__')] if rel.endswith('.__init__') else rel, path


def imports(module, path):
    """Return the absolute names of every module ``module`` imports."""
    tree = ast.parse(open(path, encoding='utf-8').read(), path)
    package = module if path.endswith('__init__.py') else module.rsplit('.', 1)[0]
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found += [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split('.')
                base = base[:len(base) - (node.level - 1)]
                name = '.'.join(base + ([node.module] if node.module else []))
            else:
                name = node.module
            found += [name] if node.module or not node.level else [
                f'{name}.{alias.name}' for alias in node.names]
    return found


def layer_of(module):
    """Return the layer (key of RULES) a module belongs to, or None (rlses_ros/__init__)."""
    for layer in sorted(RULES, key=len, reverse=True):
        if module == layer or module.startswith(layer + '.'):
            return layer
    return None


MODULES = list(sources('rlses_ros', 'plant_sim_nodes'))


@pytest.mark.parametrize('module, path', MODULES, ids=[m for m, _ in MODULES])
def test_every_import_is_allowed_by_the_layer_rules(module, path):
    layer = layer_of(module)
    if layer is None:
        return
    third_party, layers = RULES[layer]
    for name in imports(module, path):
        top = name.split('.')[0]
        if top in STDLIB or (module, top) in EXCEPTIONS:
            continue
        if top in ('rlses_ros', 'plant_sim_nodes'):
            assert any(name == a or name.startswith(a + '.') for a in layers), (
                f'{module} imports {name}: {layer} may import only {sorted(layers)}')
        else:
            assert third_party is None or top in third_party, (
                f'{module} imports {name}: {layer} may import only {sorted(third_party)}')


def test_nothing_in_rlses_ros_imports_plant_sim_nodes():
    offenders = [(m, n) for m, p in MODULES if m.startswith('rlses_ros')
                 for n in imports(m, p) if n.split('.')[0] == 'plant_sim_nodes']
    assert not offenders


def test_the_packages_form_an_acyclic_graph():
    graph = {}
    for module, path in MODULES:
        here = layer_of(module)
        if here is None:
            continue
        for name in imports(module, path):
            there = layer_of(name)
            if there is not None and there != here:
                graph.setdefault(here, set()).add(there)
    state = {}

    def visit(node, trail):
        if state.get(node) == 'done':
            return
        assert state.get(node) != 'open', f'import cycle: {" -> ".join(trail + [node])}'
        state[node] = 'open'
        for nxt in sorted(graph.get(node, ())):
            visit(nxt, trail + [node])
        state[node] = 'done'

    for node in sorted(graph):
        visit(node, [])
    assert 'rlses_ros.core' not in graph          # the core imports no other layer


def test_no_source_file_is_longer_than_500_lines():
    long = []
    for module, path in sources('rlses_ros', 'plant_sim_nodes', 'test', 'benchmarks',
                                'examples'):
        with open(path, encoding='utf-8') as f:
            lines = sum(1 for _ in f)
        if lines > 500:
            long.append(f'{module}: {lines}')
    assert not long
