"""
The launch files and the colcon install tree, checked without ros2launch (not on PyPI).

A session fixture builds the package with colcon into a temporary folder (what ``make
colcon`` does into install/); the tests read every ``launch/*.launch.xml`` like the launch
XML frontend would (arguments, ``let``, ``if``/``unless``, ``$(var ...)``,
``$(find-pkg-share ...)``, ``value-sep``), check each ``exec`` and path against that install
tree and each node against what ``rlses run`` starts (``tools.plan.node_commands``), source
``install/setup.bash`` in bash, and run one launch file's nodes to their own end.
"""

import os
from pathlib import Path
import re
import subprocess
import sys
import time
import xml.etree.ElementTree as ET

from conftest import TIMEOUT
import pytest
from rlses_ros.core.scenario import load_scenario
from rlses_ros.records.reader import read_run
from rlses_ros.tools.launchgen import launch_files, launch_name
from rlses_ros.tools.plan import node_commands
import yaml

REPO = Path(__file__).resolve().parent.parent
CONFIG = REPO / 'config'
SCENARIOS = sorted(str(p.relative_to(CONFIG)) for p in CONFIG.glob('*.yaml')) + sorted(
    str(p.relative_to(CONFIG)) for p in (CONFIG / 'paper').glob('*.yaml'))
#: the launch XML elements and attributes these files may use (all of the ROS 2 frontend)
ALLOWED = {'launch': set(), 'arg': {'name', 'default', 'description'},
           'let': {'name', 'value', 'if', 'unless'}, 'group': {'if', 'unless'},
           'node': {'pkg', 'exec', 'name', 'output', 'namespace'},
           'param': {'name', 'value', 'from', 'value-sep'}, 'remap': {'from', 'to'}}
SUBSTITUTION = re.compile(r'\$\((\S+) ([^)]*)\)')


@pytest.fixture(scope='session')
def install(tmp_path_factory):
    """Build the package with the venv's colcon (as ``make colcon``); return install/."""
    base = tmp_path_factory.mktemp('colcon')
    colcon = os.path.join(os.path.dirname(sys.executable), 'colcon')
    out = subprocess.run(
        [colcon, '--log-base', str(base / 'log'), 'build', '--base-paths', str(REPO),
         '--build-base', str(base / 'build'), '--install-base', str(base / 'install')],
        cwd=base, capture_output=True, text=True, timeout=600)
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return base / 'install'


class Launch:
    """A launch file evaluated as the XML frontend would, for given argument values."""

    def __init__(self, path, install, **arguments):
        self.install = install
        self.vars = {}
        self.nodes = {}
        root = ET.parse(path).getroot()
        assert root.tag == 'launch'
        self._walk(root, arguments)

    def substitute(self, text):
        def one(match):
            kind, arg = match.group(1), match.group(2).strip()
            if kind == 'var':
                return self.vars[arg]
            assert kind == 'find-pkg-share' and arg == 'rlses_ros', match.group(0)
            return str(self.install / 'rlses_ros' / 'share' / 'rlses_ros')
        return SUBSTITUTION.sub(one, text)

    def _active(self, element):
        for key, want in (('if', True), ('unless', False)):
            if key in element.attrib:
                value = self.substitute(element.attrib[key]).lower()
                assert value in ('true', 'false'), value
                if (value == 'true') != want:
                    return False
        return True

    def _walk(self, element, arguments):
        for child in element:
            if not isinstance(child.tag, str):
                continue                                    # a comment
            assert child.tag in ALLOWED, child.tag
            assert set(child.attrib) <= ALLOWED[child.tag], (child.tag, child.attrib)
            if not self._active(child):
                continue
            if child.tag == 'arg':
                self.vars[child.attrib['name']] = str(arguments.get(
                    child.attrib['name'], child.attrib['default']))
            elif child.tag == 'let':
                self.vars[child.attrib['name']] = self.substitute(child.attrib['value'])
            elif child.tag == 'group':
                self._walk(child, arguments)
            elif child.tag == 'node':
                self._node(child)

    def _node(self, element):
        files, params, remaps = [], {}, []
        for child in element:
            if not isinstance(child.tag, str):
                continue
            assert set(child.attrib) <= ALLOWED[child.tag], (child.tag, child.attrib)
            if child.tag == 'remap':
                remaps.append((child.attrib['from'], child.attrib['to']))
            elif 'from' in child.attrib:
                files.append(self.substitute(child.attrib['from']))
            else:
                text = self.substitute(child.attrib['value'])
                if 'value-sep' in child.attrib:
                    value = [yaml.safe_load(v) for v in text.split(child.attrib['value-sep'])]
                else:
                    value = yaml.safe_load(text)
                params[child.attrib['name']] = value
        assert element.attrib['pkg'] == 'rlses_ros'
        self.nodes[element.attrib['name']] = {
            'exec': element.attrib['exec'], 'files': files, 'params': params, 'remaps': remaps}


def planned(rel, record):
    """Return {node: (executable, overrides)} of ``rlses run`` for a scenario (no monitor)."""
    import tempfile
    with tempfile.TemporaryDirectory() as work:
        cmds, kinds, _ = node_commands(load_scenario(str(CONFIG / rel)), 'lockstep',
                                       record='run.mcap' if record else None, workdir=work)
        out = {}
        for node, argv in cmds.items():
            with open(os.path.join(work, f'{node}.params.yaml'), encoding='utf-8') as f:
                over = yaml.safe_load(f)[node]['ros__parameters']
            assert argv[-2:] == ['-r', f'__node:={node}']       # the only remap
            out[node] = (kinds[node], over)
    return out


def normalized(node, params, share_config):
    """Return parameters comparable between a launch node and the run plan."""
    out = {}
    for key, value in params.items():
        if key == 'start_gate':
            value = [g for g in value if not g.endswith(':0')]     # 'TOPIC:0': no wait
        if key == 'exit_when_done' or value == []:
            continue            # launched nodes end by themselves; [] comes from the file
        out[key] = value
    if node == 'recorder':
        out.pop('output', None)
        out['scenario_file'] = os.path.basename(out.get('scenario_file') or '')
    return out


def test_the_launch_files_are_current():
    generated = launch_files(str(CONFIG))
    assert sorted(generated) == sorted(launch_name(rel) for rel in SCENARIOS)
    assert 'scalar_rls.launch.xml' in generated and 'paper_abs_rls.launch.xml' in generated
    for name, text in generated.items():
        path = REPO / 'launch' / name
        assert path.is_file() and path.read_text() == text, (
            f'{path} is stale: run `rlses launch-files`')


@pytest.mark.parametrize('record', [True, False])
@pytest.mark.parametrize('rel', SCENARIOS)
def test_launch_file_starts_what_rlses_run_starts(rel, record, install):
    share = install / 'rlses_ros' / 'share' / 'rlses_ros'
    installed = share / 'launch' / launch_name(rel)
    assert installed.is_file(), installed
    launch = Launch(installed, install, record=str(record).lower())
    plan = planned(rel, record)
    assert sorted(launch.nodes) == sorted(plan)
    for node, (executable, over) in plan.items():
        got = launch.nodes[node]
        assert got['exec'] == executable
        exe = install / 'rlses_ros' / 'lib' / 'rlses_ros' / got['exec']
        assert exe.is_file() and os.access(exe, os.X_OK), exe
        assert got['files'] == [str(share / 'config' / rel)]     # the scenario, installed
        assert Path(got['files'][0]).is_file()
        assert got['remaps'] == []                               # the name is the __node
        if node == 'recorder':
            assert got['params']['scenario_file'] == got['files'][0]
            assert got['params']['output'] == os.path.splitext(os.path.basename(rel))[0] + \
                '.mcap'
        assert normalized(node, got['params'], share) == normalized(node, over, share), node


def test_launch_arguments_reach_the_nodes(install):
    path = install / 'rlses_ros' / 'share' / 'rlses_ros' / 'launch' / 'abs_rls.launch.xml'
    launch = Launch(path, install, seed=7, duration=2.5, output='/tmp/x.mcap')
    assert launch.nodes['plant']['params']['seed'] == 7
    assert launch.nodes['plant']['params']['duration'] == 2.5
    assert launch.nodes['recorder']['params']['seed'] == 7
    assert launch.nodes['recorder']['params']['output'] == '/tmp/x.mcap'
    assert launch.nodes['plant']['exec'] == 'abs_wheel_plant'


def test_source_install_setup_bash(install, tmp_path):
    """``source install/setup.bash`` sets up the package like on a ROS machine."""
    script = (f'source {install}/setup.bash && echo "AMENT=$AMENT_PREFIX_PATH" && '
              f'{sys.executable} -c "from ament_index_python.packages import '
              "get_package_share_directory as g; print('SHARE=' + g('rlses_ros'))\" && "
              f'{install}/rlses_ros/lib/rlses_ros/rlses params es_controller')
    out = subprocess.run(['bash', '-c', script], capture_output=True, text=True, timeout=120,
                         env={k: v for k, v in os.environ.items() if k != 'AMENT_PREFIX_PATH'})
    assert out.returncode == 0, out.stderr
    lines = out.stdout.splitlines()
    assert f'AMENT={install}/rlses_ros' in lines
    assert f'SHARE={install}/rlses_ros/share/rlses_ros' in lines
    assert '| `mode` | `lockstep` |' in out.stdout


def test_launched_nodes_run_to_their_end_and_exit_0(install, nodes, tmp_path):
    """The nodes of scalar_rls.launch.xml, started as ros2 launch would, end by themselves."""
    share = install / 'rlses_ros' / 'share' / 'rlses_ros'
    output = tmp_path / 'launched.mcap'
    launch = Launch(share / 'launch' / 'scalar_rls.launch.xml', install, duration=0.5,
                    output=str(output))
    lib = install / 'rlses_ros' / 'lib' / 'rlses_ros'
    procs = {}
    for name in ('recorder', 'plant', 'estimator', 'controller'):
        node = launch.nodes[name]
        inline = tmp_path / f'{name}.launch_params.yaml'       # as launch_ros passes them
        inline.write_text(yaml.safe_dump({name: {'ros__parameters': node['params']}}))
        argv = [str(lib / node['exec']), '--ros-args', '--params-file', node['files'][0],
                '--params-file', str(inline), '-r', f'__node:={name}']
        procs[name] = nodes.start(name, argv)
    deadline = time.monotonic() + TIMEOUT
    while any(p.poll() is None for p in procs.values()):
        assert time.monotonic() < deadline, {n: p.poll() for n, p in procs.items()}
        time.sleep(0.05)           # polling the processes' exit, not synchronising
    logs = {n: Path(p.log_path).read_text(errors='replace') for n, p in procs.items()}
    assert {n: p.returncode for n, p in procs.items()} == dict.fromkeys(procs, 0), logs
    for name in ('plant', 'estimator', 'controller'):
        assert f'{name} (' in logs[name] and 'lockstep, T=0.01 s' in logs[name], logs[name]
    assert 'run complete: exiting' in logs['recorder'], logs['recorder']
    record = read_run(str(output))
    assert not record.truncated
    for topic in ('y', 'theta', 'theta_hat', 'gradient', 'plant_state'):
        assert record.count(topic) == 50, (topic, record.count(topic))
