"""The 10-seed learning measurement of the README's Results: `emrl reproduce` with its flags.

    python benchmarks/learning.py [extra emrl reproduce flags, e.g. --workers 1]

is `emrl reproduce --seeds 10 --first-seed 10 --episodes 40 --out runs/reproduce`: every
(task, preset: emrl and previous) on the held-out seeds 10-19; runs already finished are
read back, not redone.
"""

import sys

from emrl import cli

COMMAND = ["reproduce", "--seeds", "10", "--first-seed", "10", "--episodes", "40",
           "--out", "runs/reproduce"]

if __name__ == "__main__":
    sys.exit(cli.main(COMMAND + sys.argv[1:]))
