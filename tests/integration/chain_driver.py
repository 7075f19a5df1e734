"""Drives a running ROS 1 graph through recorded steps (run by test_chain.py as a ROS
node of its own: rospy allows one node a process).

Usage: python chain_driver.py STEPS.pkl OUT.json MODE [MODE ...]
"""

from __future__ import annotations

import dataclasses
import json
import pickle
import sys

from adaptive_autonomy.graph.lockstep import drive
from adaptive_autonomy.transport.ros1 import Ros1Bus


def main() -> None:
    steps_path, out_path, *modes = sys.argv[1:]
    with open(steps_path, "rb") as fh:
        steps = pickle.load(fh)
    bus = Ros1Bus("chain_driver")
    out = {m: [dataclasses.asdict(o) for o in drive(bus, steps, m, settle_s=1.5)] for m in modes}
    with open(out_path, "w") as fh:
        json.dump(out, fh)
    bus.close()


if __name__ == "__main__":
    main()
