"""Packaging: the CLI answers --help, and colcon builds an installable package."""
import os
from pathlib import Path
import shutil
import signal
import subprocess
import sys
import time

import pytest

from aftdo_ros import cli

ROOT = Path(__file__).resolve().parent.parent
BIN = Path(sys.executable).parent
NODES = ['sim_node', 'fault_injector_node', 'observer_node', 'position_node',
         'attitude_node', 'recorder_node']


def test_every_subcommand_has_help(capsys):
    parser = cli.build_parser()
    sub = next(a for a in parser._actions if a.dest == 'command')
    assert set(sub.choices) >= {'sim', 'bench'}
    for name in sub.choices:
        with pytest.raises(SystemExit) as exc:
            cli.main([name, '--help'])
        assert exc.value.code == 0
        assert f'usage: aftdo {name}' in capsys.readouterr().out


def test_package_xml_declares_ament_python_and_deps():
    text = (ROOT / 'package.xml').read_text()
    assert '<package format="3">' in text
    assert '<build_type>ament_python</build_type>' in text
    for dep in ['rclpy', 'std_msgs', 'geometry_msgs', 'sensor_msgs', 'nav_msgs',
                'rosgraph_msgs', 'python3-numpy', 'python3-scipy']:
        assert f'<exec_depend>{dep}</exec_depend>' in text


@pytest.mark.slow
@pytest.mark.ros
def test_colcon_build_installs_executables(tmp_path):
    colcon = BIN / 'colcon'
    if not colcon.exists():
        pytest.fail('colcon is not installed in the venv (requirements-dev.txt lists it)')
    src = tmp_path / 'ws' / 'src' / 'aftdo_ros'
    files = subprocess.run(['git', 'ls-files'], cwd=ROOT, capture_output=True, text=True,
                           check=True).stdout.split()
    for rel in files:
        if (ROOT / rel).is_file():
            (src / rel).parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(ROOT / rel, src / rel)
    ws = tmp_path / 'ws'
    env = dict(os.environ, PATH=f'{BIN}:{os.environ["PATH"]}')
    build = subprocess.run([str(colcon), 'build'], cwd=ws, env=env, capture_output=True,
                           text=True, timeout=300)
    assert build.returncode == 0, build.stdout + build.stderr
    lib = ws / 'install' / 'aftdo_ros' / 'lib' / 'aftdo_ros'
    for name in NODES + ['aftdo']:
        assert os.access(lib / name, os.X_OK), f'{name} missing from {lib}'
    share = ws / 'install' / 'aftdo_ros' / 'share'
    assert (share / 'ament_index' / 'resource_index' / 'packages' / 'aftdo_ros').is_file()
    assert (share / 'aftdo_ros' / 'package.xml').is_file()
    # After sourcing the workspace, the installed CLI runs from the install tree
    # and finds the installed config/ (not the source checkout).
    script = (f'source {ws}/install/setup.bash && cd {tmp_path} && '
              f'{lib}/aftdo --help >/dev/null && '
              f'python -c "import aftdo_ros, aftdo_ros.core.paths as p; '
              f'print(aftdo_ros.__file__); print(p.config_dir())"')
    run = subprocess.run(['bash', '-c', script], env=env, capture_output=True, text=True,
                         timeout=120)
    assert run.returncode == 0, run.stderr
    module_file, config = run.stdout.split()
    assert module_file.startswith(str(ws / 'install'))
    assert config.startswith(str(share / 'aftdo_ros'))
    assert (share / 'aftdo_ros' / 'config' / 'scenarios' / 'paper_b.yaml').is_file()
    assert (share / 'aftdo_ros' / 'launch' / 'aftdo.launch.py').is_file()
    # The installed node executables start (what `ros2 run aftdo_ros <node>` runs),
    # stay up, and stop cleanly on SIGTERM.
    for name, params in [('fault_injector_node', ['-p', 'scenario:=paper_b']),
                         ('recorder_node', ['-p', f'output:={tmp_path / "bag"}'])]:
        cmd = f'source {ws}/install/setup.bash && exec {lib}/{name} --ros-args ' + ' '.join(params)
        proc = subprocess.Popen(['bash', '-c', cmd], env=env, cwd=tmp_path,
                                stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            time.sleep(4.0)
            assert proc.poll() is None, f'{name} exited early: {proc.stdout.read()}'
            proc.send_signal(signal.SIGTERM)
            out, _ = proc.communicate(timeout=30)
        finally:
            if proc.poll() is None:
                proc.kill()
        assert proc.returncode == 0, f'{name} exit {proc.returncode}: {out}'
        assert 'Traceback' not in out, out
