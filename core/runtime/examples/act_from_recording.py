#!/usr/bin/env python3
"""Drives an efflow policy bundle through recorded observations from Python (numpy arrays
through the runtime's ctypes binding, efflow_runtime.py).

    act_from_recording.py POLICY.efpb RECORDING.txt [NFE]

The recording is act_from_recording.c's: one control step per line, the values of every input
in the policy's order. Prints each step's action (%.17g) on stdout.
"""
import sys

import numpy as np

from efflow_runtime import Policy


def main(argv):
    if len(argv) not in (3, 4):
        print("usage: act_from_recording.py POLICY.efpb RECORDING.txt [NFE]", file=sys.stderr)
        return 2
    with Policy(argv[1]) as policy:
        if len(argv) == 4:
            policy.nfe = int(argv[3])
        policy.reset(seed=0)
        sizes = [(name, shape) for name, (_, shape) in policy.inputs.items()]
        with open(argv[2]) as recording:
            for line in recording:
                if line.startswith("#") or not line.strip():
                    continue
                values = np.array(line.split(), dtype=np.float32)
                observation, offset = {}, 0
                for name, shape in sizes:
                    n = int(np.prod(shape))
                    observation[name] = values[offset:offset + n].reshape(shape)
                    offset += n
                action = policy.act(observation)
                print(" ".join("%.17g" % a for a in action))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
