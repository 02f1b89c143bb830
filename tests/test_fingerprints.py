"""Each shipped preset learns exactly as it did when the fingerprints were recorded.

`tests/data/fingerprints.json` holds, per configuration, every net's unit count and sums and
the critic's arrays' sums after a short run of seed 3 (`benchmarks/fingerprint.py`, which
prints them); a refactoring must reproduce them to the last digit.
"""

import json

import pytest
from fingerprint import RECORDED, config_of, fingerprint  # benchmarks/fingerprint.py

DATA = json.loads(RECORDED.read_text())


@pytest.mark.parametrize("key", sorted(DATA), ids=lambda key: key.replace("=", ":"))
def test_a_short_run_matches_its_recorded_fingerprint(key):
    recorded = DATA[key]
    assert fingerprint(config_of(key), recorded["seed"], recorded["episodes"]) == \
        recorded["fingerprint"]


def test_a_changed_value_changes_the_fingerprint():
    key = "pendulum/swingup/emrl"
    recorded = DATA[key]
    changed = config_of(key + "+temperature=0.16")
    assert fingerprint(changed, recorded["seed"], 3) != fingerprint(config_of(key),
                                                                    recorded["seed"], 3)
