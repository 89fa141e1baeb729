#!/usr/bin/env python3
"""Record now, replay later: run the wet disk with the scaling law (examples/rebound_disk.py),
then answer some of its collisions again with SPH and compare.

    python examples/replay.py [--url URL] [--collisions 2] [--particles 300] [--log FILE]

With --log FILE (a log written by rebound_disk.py --log) it replays that run's collisions;
otherwise it runs the disk first. Prints the comparison table (Markdown) and the aggregate
as JSON.
"""

import argparse
import contextlib
import json
import math
import os
import sys
import tempfile

from collide_client import Client, replay
from collide_client.local import LocalServer
from collide_client.rebound import Resolver

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from rebound_disk import wet_disk  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--url", help="a running collide service (default: start one)")
    ap.add_argument("--token")
    ap.add_argument("--log", help="a collision log to replay (default: run the disk now)")
    ap.add_argument("--collisions", type=int, default=2, help="how many of the logged collisions to replay")
    ap.add_argument("--particles", type=int, default=300, help="SPH particles per collision")
    ap.add_argument("--end-time-factor", type=float, default=None, help="SPH run length in collision times")
    ap.add_argument("--campaign", default="replay")
    args = ap.parse_args()

    with contextlib.ExitStack() as stack:
        url = args.url or stack.enter_context(LocalServer(workers=2))
        client = Client(url, token=args.token)
        log = args.log
        if log is None:
            folder = stack.enter_context(tempfile.TemporaryDirectory(prefix="collide-replay-"))
            log = os.path.join(folder, "collisions.jsonl")
            sim, water = wet_disk(40, 30.0, 2)
            resolver = Resolver(client, inflation=30.0, water=water, log=log)
            resolver.install(sim)
            resolver.integrate(sim, 100 * 2 * math.pi)
        entries = replay.load_log(log)[: args.collisions]
        if not entries:
            print("the log holds no collisions", file=sys.stderr)
            return 1
        run = {"particles": args.particles, "end_time_factor": args.end_time_factor}
        batch = replay.submit(client, entries, run=run, campaign=args.campaign)
        client.wait(batch, progress=sys.stderr.isatty())
        sph = client.results(batch)
    rows = replay.compare(entries, sph)
    print(replay.table(rows))
    print(json.dumps({"batch": batch, "aggregate": replay.aggregate(rows)}, indent=2))
    return 0 if all(r is not None for r in sph) else 1


if __name__ == "__main__":
    sys.exit(main())
