#!/usr/bin/env python3
"""A policy bundle in the user's own control loop, from Python: the observations come from the
user's simulator or robot (here a stand-in that moves the end effector along the actions), as
numpy arrays, one dict per control step, through the runtime's ctypes binding
(efflow_runtime.py). For a data-only run (efflow train of a dataset efflow does not simulate)
this is how the policy acts at all.

    act_in_own_loop.py POLICY.efpb [STEPS]

Prints each step's action (%.17g) on stdout; the same bundle, seed and steps print the same.
"""
import sys

import numpy as np

from efflow_runtime import Policy


def stand_in_observation(inputs, step, eef_pos):
    """Values of every input the bundle lists, of its shape: the end effector where the last
    actions put it, the rest smooth functions of the step."""
    observation = {}
    for name, (_, shape) in inputs.items():
        n = int(np.prod(shape))
        if name.endswith("_pos") and n == 3:
            values = eef_pos
        elif name.endswith("_quat") and n == 4:
            yaw = 0.02 * step
            values = np.array([0.0, 0.0, np.sin(yaw / 2), np.cos(yaw / 2)])
        else:
            values = np.sin(0.1 * step + np.arange(n))
        observation[name] = np.asarray(values, dtype=np.float32).reshape(shape)
    return observation


def main(argv):
    if len(argv) not in (2, 3):
        print("usage: act_in_own_loop.py POLICY.efpb [STEPS]", file=sys.stderr)
        return 2
    steps = int(argv[2]) if len(argv) == 3 else 24
    with Policy(argv[1]) as policy:
        policy.reset(seed=0)
        eef_pos = np.array([0.0, 0.0, 0.2])
        for step in range(steps):
            action = policy.act(stand_in_observation(policy.inputs, step, eef_pos))
            if action.shape != (7,) or not np.all(np.isfinite(action)):
                print("act_in_own_loop: step %d: action %r" % (step, action), file=sys.stderr)
                return 1
            eef_pos = action[:3]  # the stand-in robot goes where the policy says
            print(" ".join("%.17g" % a for a in action))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
