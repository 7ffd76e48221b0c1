"""Frame transforms of a plant's bodies (pure numpy; the Foxglove view publishes them).

Each model's ``frames(t, position)`` (next to its ``markers``) returns the transforms of
every body from the joint positions a ``joint_states`` message carries, as :class:`FrameSpec`
(parent -> child, translation in m, rotation as a unit quaternion x, y, z, w), with the link
names a URDF of the mechanism would use (``world`` -> ``base_link`` -> ``link_1`` ...), so a
tf2 /tf topic can follow later without renaming. ``tree`` turns world poses into the
parent-relative transforms a transform tree holds; ``world_poses`` composes them back.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class FrameSpec:
    parent: str
    child: str
    translation: tuple          # (x, y, z) [m] of the child's origin in the parent frame
    rotation: tuple             # unit quaternion (x, y, z, w) of the child's axes in the parent frame


def quat_from_matrix(R) -> tuple:
    """Unit quaternion (x, y, z, w) of a rotation matrix (w >= 0)."""
    R = np.asarray(R, float)
    tr = R[0, 0] + R[1, 1] + R[2, 2]
    if tr > 0:
        s = math.sqrt(tr + 1.0) * 2
        q = ((R[2, 1] - R[1, 2]) / s, (R[0, 2] - R[2, 0]) / s, (R[1, 0] - R[0, 1]) / s, 0.25 * s)
    elif R[0, 0] > R[1, 1] and R[0, 0] > R[2, 2]:
        s = math.sqrt(1.0 + R[0, 0] - R[1, 1] - R[2, 2]) * 2
        q = (0.25 * s, (R[0, 1] + R[1, 0]) / s, (R[0, 2] + R[2, 0]) / s, (R[2, 1] - R[1, 2]) / s)
    elif R[1, 1] > R[2, 2]:
        s = math.sqrt(1.0 + R[1, 1] - R[0, 0] - R[2, 2]) * 2
        q = ((R[0, 1] + R[1, 0]) / s, 0.25 * s, (R[1, 2] + R[2, 1]) / s, (R[0, 2] - R[2, 0]) / s)
    else:
        s = math.sqrt(1.0 + R[2, 2] - R[0, 0] - R[1, 1]) * 2
        q = ((R[0, 2] + R[2, 0]) / s, (R[1, 2] + R[2, 1]) / s, 0.25 * s, (R[1, 0] - R[0, 1]) / s)
    q = np.array(q)
    q /= np.linalg.norm(q)
    return tuple(float(v) for v in (q if q[3] >= 0 else -q))


def matrix_from_quat(q) -> np.ndarray:
    x, y, z, w = q
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                     [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                     [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def tree(poses: dict, parents: dict, root: str = 'world') -> list:
    """FrameSpecs parent -> child from world poses ``{name: (p (3,), R (3, 3))}`` and the
    parent of each body (``root`` has the identity pose), in the order of ``parents``."""
    poses = dict(poses)
    poses.setdefault(root, (np.zeros(3), np.eye(3)))
    out = []
    for child, parent in parents.items():
        pp, Rp = poses[parent]
        pc, Rc = poses[child]
        t = Rp.T @ (np.asarray(pc, float) - np.asarray(pp, float))
        out.append(FrameSpec(parent, child, tuple(float(v) for v in t), quat_from_matrix(Rp.T @ Rc)))
    return out


def world_poses(frames, root: str = 'world') -> dict:
    """name -> (p, R) in ``root`` by composing the transforms (a check of ``tree``, and what a
    transform tree's consumer computes)."""
    out = {root: (np.zeros(3), np.eye(3))}
    pending = list(frames)
    while pending:
        rest = []
        for f in pending:
            if f.parent in out:
                pp, Rp = out[f.parent]
                out[f.child] = (pp + Rp @ np.asarray(f.translation), Rp @ matrix_from_quat(f.rotation))
            else:
                rest.append(f)
        if len(rest) == len(pending):
            raise ValueError(f'frames not connected to {root!r}: {sorted({f.parent for f in rest})}')
        pending = rest
    return out
