"""Each shipped configuration learns exactly as it did when the fingerprints were recorded.

`tests/data/fingerprints.json` holds, per configuration, every net's unit count and sums and
the critic's arrays' sums after a short run of seed 3 (`emrl.fingerprint`); a refactoring
must reproduce them to the last digit. `python benchmarks/fingerprint.py --all` prints them.
"""

import json
import pathlib

import pytest

from emrl.config import default_config
from emrl.fingerprint import fingerprint

DATA = json.loads((pathlib.Path(__file__).parent / "data" / "fingerprints.json").read_text())
_OLD = {"emrl": ("softmax", "default"), "previous": ("gradient", "default"),
        "faithful": ("softmax", "faithful")}


def _config(key):
    import dataclasses
    domain, task, rest = key.split("/")
    name, _, override = rest.partition("+")
    config = default_config(domain, task, *_OLD[name])
    if override:
        config = dataclasses.replace(config, advantage_model=False)
    return config


@pytest.mark.parametrize("key", sorted(DATA))
def test_a_short_run_matches_its_recorded_fingerprint(key):
    recorded = DATA[key]
    assert fingerprint(_config(key), recorded["seed"], recorded["episodes"]) == \
        recorded["fingerprint"]
