"""The wheel ships the MJCF models: a regular install, outside the source tree, loads every task."""

import pathlib
import subprocess
import sys
import sysconfig
import venv

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]


@pytest.mark.wheel
def test_wheel_install_loads_every_task(tmp_path):
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-q", "-w",
                    str(tmp_path / "dist"), str(ROOT)], check=True)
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
    )
    result = subprocess.run([python, "-c", script], cwd=tmp_path, capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    assert result.stdout.split("\n")[:2] == ["pendulum swingup", "acrobot balance"]
    console = subprocess.run([target / "bin" / "emrl", "tasks"], cwd=tmp_path,
                             capture_output=True, text=True)
    assert console.returncode == 0 and "acrobot balance" in console.stdout
