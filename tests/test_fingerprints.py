"""Each shipped preset learns exactly as it did when the fingerprints were recorded.

`tests/data/fingerprints.json` holds, per configuration, every net's unit count and sums and
the critic's arrays' sums after a short run of seed 3 (`benchmarks/fingerprint.py`, which
prints them); a refactoring must reproduce them to the last digit. Each is computed by the
script in a process of its own, on its one numeric platform (NumPy's AVX2 loops, OpenBLAS's
Haswell kernels: an x86-64 machine with AVX2), so that the same code gives the same bits on
any such machine.
"""

import json
import os
import subprocess
import sys

import pytest
from fingerprint import RECORDED, config_of, fingerprint  # benchmarks/fingerprint.py

DATA = json.loads(RECORDED.read_text())
SCRIPT = RECORDED.parents[2] / "benchmarks" / "fingerprint.py"


def _script_fingerprint(key: str, seed: int, episodes: int, env: dict | None = None) -> dict:
    """The script's fingerprint of a recorded key (DOMAIN/TASK/PRESET+KEY=VALUE...), run with
    the environment `env` (default: this process's)."""
    name, *overrides = key.split("+")
    domain, task, preset = name.split("/")
    command = [sys.executable, str(SCRIPT), "--task", f"{domain}/{task}", "--preset", preset,
               "--seed", str(seed), "--episodes", str(episodes), "--json"]
    command += [argument for item in overrides for argument in ("--set", item)]
    done = subprocess.run(command, capture_output=True, text=True, env=env)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


@pytest.mark.parametrize("key", sorted(DATA), ids=lambda key: key.replace("=", ":"))
def test_a_short_run_matches_its_recorded_fingerprint(key):
    recorded = DATA[key]
    assert _script_fingerprint(key, recorded["seed"], recorded["episodes"]) == \
        recorded["fingerprint"]


def test_the_script_gives_the_same_bits_whatever_platform_its_caller_is_on():
    """On NumPy's baseline loops and OpenBLAS's oldest kernels a run's last bits change
    within two episodes; the script, started there, runs on PLATFORM and does not."""
    other = {**os.environ, "NPY_ENABLE_CPU_FEATURES": "X86_V2", "OPENBLAS_CORETYPE": "Prescott"}
    key, seed, episodes = "pendulum/swingup/emrl", 3, 2
    in_place = ("import json, sys; sys.path.insert(0, sys.argv[1]);"
                "from fingerprint import config_of, fingerprint;"
                f"print(json.dumps(fingerprint(config_of({key!r}), {seed}, {episodes})))")
    done = subprocess.run([sys.executable, "-c", in_place, str(SCRIPT.parent)], env=other,
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    on_platform = _script_fingerprint(key, seed, episodes)
    assert json.loads(done.stdout) != on_platform
    assert _script_fingerprint(key, seed, episodes, env=other) == on_platform


def test_a_changed_value_changes_the_fingerprint():
    key = "pendulum/swingup/emrl"
    recorded = DATA[key]
    changed = config_of(key + "+temperature=0.16")
    assert fingerprint(changed, recorded["seed"], 3) != fingerprint(config_of(key),
                                                                    recorded["seed"], 3)
