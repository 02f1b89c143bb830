"""The wheel ships every package and the MJCF models: a regular install, outside the source
tree, loads every task and builds the agent of every preset."""

import pathlib
import shutil
import subprocess
import sys
import sysconfig
import venv

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.wheel
def test_wheel_install_loads_every_task(tmp_path):
    # Built from a copy of the sources: a build/ folder left in the checkout would let a
    # package missing from pyproject.toml into the wheel.
    source = tmp_path / "source"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        "build", "dist", ".git", ".venv", "runs", "videos", "*.egg-info", "__pycache__"))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp_path / "dist"), str(source)], check=True)
    wheel, = (tmp_path / "dist").glob("emrl-*.whl")
    target = tmp_path / "venv"
    venv.create(target, with_pip=True)
    python = target / "bin" / "python"
    subprocess.run([python, "-m", "pip", "install", "-q", "--no-deps", "--no-index", str(wheel)],
                   check=True)
    # The dependencies come from the test's own environment, by a path file (its editable
    # emrl is not seen: .pth files inside an added path are not processed).
    site = subprocess.run([python, "-c", "import sysconfig; print(sysconfig.get_path('purelib'))"],
                          capture_output=True, text=True, check=True).stdout.strip()
    pathlib.Path(site, "deps.pth").write_text(sysconfig.get_path("purelib") + "\n")
    script = (
        "import suite, emrl\n"
        f"assert suite.__file__.startswith({str(target)!r}), suite.__file__\n"
        "for domain, task in suite.ALL_TASKS:\n"
        "    env = suite.load(domain, task)\n"
        "    env.reset()\n"
        "    env.step([0.0])\n"
        "    print(domain, task)\n"
        "from emrl import presets\n"
        "from emrl.agent import Agent\n"
        "for domain, task, name in presets.COLUMNS:\n"
        "    Agent(presets.preset(domain, task, name), 5.0)\n"
    )
    result = subprocess.run([python, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split("\n")[:2] == ["pendulum swingup", "acrobot balance"]
    console = subprocess.run([target / "bin" / "emrl", "tasks"], cwd=tmp_path,
                             capture_output=True, text=True)
    assert console.returncode == 0 and "acrobot balance" in console.stdout
