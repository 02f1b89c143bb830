"""Long-run soak: many episodes of one task, checking finiteness, unit counts and memory.

    python benchmarks/soak.py DOMAIN TASK [--episodes 300] [--seed 0]

Training stops with emrl.run.NumericalError if any network state turns non-finite; every 25
episodes this prints the unit counts, the success fraction and the process's resident memory,
before and after glibc's malloc_trim(0): the first grows while the allocator keeps freed
blocks of the NGnets' temporary arrays, the second is what is still held (Linux, glibc).
"""

import argparse
import ctypes
import resource

from emrl import presets, run


def resident_mib() -> float:
    """Current resident set size of this process, MiB (from /proc)."""
    with open("/proc/self/statm") as file:
        pages = int(file.read().split()[1])
    return pages * resource.getpagesize() / 2**20


def trimmed_mib() -> float:
    """Resident memory after returning the allocator's free blocks to the system, MiB."""
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc: report the plain figure
        pass
    return resident_mib()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("domain")
    parser.add_argument("task")
    parser.add_argument("--episodes", type=int, default=300)
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    def progress(row):
        if row["episode"] % 25 == 0 or row["episode"] == 1:
            print(f"episode {row['episode']:>4}: critic units {row['critic_units']:>4}, actor "
                  f"units {row['actor_units']:>4}, success {row['success_fraction']:.2f}, "
                  f"RSS {resident_mib():.0f} MiB, after malloc_trim {trimmed_mib():.0f} MiB, "
                  f"{row['wall_time']:.0f} s", flush=True)

    if args.episodes < 1:
        parser.error(f"--episodes must be >= 1; got {args.episodes}")
    try:
        cfg = presets.preset(args.domain, args.task)
    except ValueError as error:
        parser.error(str(error))
    run.train(cfg, args.seed, args.episodes, progress=progress)
    print(f"{args.episodes} episodes, no non-finite value")


if __name__ == "__main__":
    main()
