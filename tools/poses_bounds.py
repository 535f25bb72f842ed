"""Reads an LLFF poses_bounds.npy for the tools here: views x 17, or one line and exit."""
import sys
import numpy as np


def load_poses_bounds(path):
    try:
        pb = np.load(path)
    except (OSError, ValueError) as e:
        sys.exit('%s: not a .npy array (%s)' % (path, str(e).splitlines()[0] if str(e) else type(e).__name__))
    if pb.ndim != 2 or pb.shape[1] != 17:
        sys.exit('%s: shape %s, not views x 17 (poses_bounds.npy)' % (path, pb.shape))
    return pb
