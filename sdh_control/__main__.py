"""``python -m sdh_control``: print a summary of the hand model and the thesis reference
grasp (proximal -45 deg, distal +45 deg) as a quick check of an installation."""

from __future__ import annotations

import argparse
import math
import sys

import numpy as np


def run(*, urdf: str | None = None) -> str:
    """Summary text of the model at ``urdf`` (default: the shipped planar SDH)."""
    from sdh_control import ComputedTorque, HandModel, ObjectModel, PadPoint

    hand = HandModel(urdf)
    q = hand.configuration((0.0, 0.0), [-math.pi / 4, math.pi / 4, -math.pi / 4, math.pi / 4])
    contacts = (PadPoint("f1_distal_pad", 0.02128), PadPoint("f2_distal_pad", 0.02128))
    ct = ComputedTorque(hand, ObjectModel(0.25, 0.0769))
    hand.update(q)
    x = np.array([0.0, hand.pad_point_world(contacts[0])[2], 0.0])
    z3 = np.zeros(3)
    res = ct.compute(q, np.zeros(6), contacts, x, z3, x, z3, z3, 2.4525)
    kin = res.kinematics
    qual = kin.quality()
    lines = [
        hand.summary(),
        "reference grasp (thesis 4-2-2): proximal -45 deg, distal +45 deg, block r = 76.9 mm",
        f"  contact points (x, z): {np.round(kin.points[:, [0, 2]], 5).tolist()} m",
        f"  J_h (contact frames): {np.round(kin.J, 4).tolist()}",
        f"  grip torques for 2.45 N: {np.round(res.tau_grip_nm, 4).tolist()} N m",
        f"  torques holding 0.25 kg at a 2.45 N squeeze (SDH finger weights compensated): {np.round(res.tau_nm, 4).tolist()} N m",
        f"  GQM Q2 = {qual.q2:.4f}, Q1 = {qual.q1:.4f}, Q3 = {qual.q3:.3e}",
    ]
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m sdh_control", description=__doc__)
    parser.add_argument("--urdf", help="URDF file (default: the shipped planar SDH)")
    args = parser.parse_args(argv)
    try:
        print(run(urdf=args.urdf))
    except (FileNotFoundError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
