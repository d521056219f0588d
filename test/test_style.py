"""Code style: flake8 clean at 99 columns (setup.cfg), as STYLE.md asks."""
from pathlib import Path
import subprocess
import sys

ROOT = Path(__file__).resolve().parent.parent


def test_flake8_clean():
    run = subprocess.run([sys.executable, '-m', 'flake8', 'aftdo_ros', 'test', 'launch',
                          'setup.py'], cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stdout + run.stderr


def test_core_never_imports_rclpy():
    code = ('import pkgutil, importlib, sys, aftdo_ros.core as c\n'
            'for m in pkgutil.walk_packages(c.__path__, "aftdo_ros.core."):\n'
            '    importlib.import_module(m.name)\n'
            'print(sorted(k for k in sys.modules if k.split(".")[0] == "rclpy"))')
    run = subprocess.run([sys.executable, '-c', code], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    assert run.stdout.strip() == '[]'
