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
    offenders = [str(p.relative_to(ROOT)) for p in (ROOT / 'aftdo_ros' / 'core').rglob('*.py')
                 if 'import rclpy' in p.read_text() or 'from rclpy' in p.read_text()]
    assert offenders == []
