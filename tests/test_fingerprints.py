"""Each shipped preset learns exactly as it did when the fingerprints were recorded.

`tests/data/fingerprints.json` holds, per configuration, every net's unit count and sums and
the critic's arrays' sums after a short run of seed 3 (`emrl.fingerprint`); a refactoring
must reproduce them to the last digit. `python benchmarks/fingerprint.py` prints them.
"""

import json
import pathlib

import pytest

from emrl.fingerprint import fingerprint
from emrl.presets import preset, with_overrides

DATA = json.loads((pathlib.Path(__file__).parent / "data" / "fingerprints.json").read_text())


def config_of(key: str):
    """The config a key names: DOMAIN/TASK/PRESET, then +KEY=VALUE overrides."""
    name, *overrides = key.split("+")
    domain, task, preset_name = name.split("/")
    return with_overrides(preset(domain, task, preset_name),
                          dict(item.split("=") for item in overrides))


@pytest.mark.parametrize("key", sorted(DATA))
def test_a_short_run_matches_its_recorded_fingerprint(key):
    recorded = DATA[key]
    assert fingerprint(config_of(key), recorded["seed"], recorded["episodes"]) == \
        recorded["fingerprint"]
