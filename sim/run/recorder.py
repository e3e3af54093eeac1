"""The time series of a run: one row per recorded control tick (see :mod:`sim.analysis.metrics` for
what is derived from them)."""

from __future__ import annotations

import math

import numpy as np

from sdh_control.grasp_controller import ControlOutput
from sdh_control.measurement import Measurement
from sim.physics.sensors import TrueContact

__all__ = ["Recorder", "finger_contact_summary"]


class Recorder:
    """The time series, one row per recorded step: kept as the rows' tuples and the sphere
    arrays they come with, turned into arrays a block at a time (every ``BLOCK`` rows) and
    when the result is read (no per-row array writes).

    Parameters
    ----------
    n: expected number of rows (unused since the rows are kept in blocks; kept for callers);
    n_spheres: spheres of the item (their centres are kept too).
    """

    FIELDS = (
        "t", "phase", "fn_ref", "fn_meas", "fn_true", "gqm", "slip_raw_1", "slip_raw_2",
        "slip_f_1", "slip_f_2", "palm_x", "palm_z", "item_x", "item_z", "est_x", "est_z",
        "pen_max", "tau_1", "tau_2", "tau_3", "tau_4", "kinetic",
        "q_1", "q_2", "q_3", "q_4", "mass_est",
        "c1_x", "c1_z", "c1_fx", "c1_fz", "c2_x", "c2_z", "c2_fx", "c2_fz", "floor_fn",
    )
    BLOCK = 1024  # rows per array block

    def __init__(self, n: int, n_spheres: int) -> None:
        self.n_spheres = n_spheres
        self._rows: list[tuple[float, ...]] = []
        self._spheres: list[np.ndarray] = []
        self._blocks: list[tuple[np.ndarray, np.ndarray]] = []  # (rows, sphere (x, z)) arrays
        self.n = 0

    def add(self, spheres: np.ndarray, row: tuple[float, ...]) -> None:
        """One row, the values in ``FIELDS`` order, and the sphere centres (n, 3) [m] (an array
        the caller does not change afterwards: it is kept until its block is built)."""
        self._rows.append(row)
        self._spheres.append(spheres)
        self.n += 1
        if len(self._rows) == self.BLOCK:
            self._flush()

    def _flush(self) -> None:
        """The rows kept so far as one block of arrays."""
        if self._rows:
            rows = np.array(self._rows, dtype=float)
            if rows.shape[1] != len(self.FIELDS):
                raise ValueError(f"a recorder row must hold {len(self.FIELDS)} values, got {rows.shape[1]}")
            self._blocks.append((rows, np.array(self._spheres, dtype=float)[:, :, ::2]))  # (x, z) of each sphere
            self._rows, self._spheres = [], []

    def add_tick(
        self, t: float, phase_index: int, out: ControlOutput, meas: Measurement, contacts: list[TrueContact],
        spheres: np.ndarray, centre: list[float], q: list[float], tau: list[float], penetration_m: float,
        kinetic: float, floor_fn: float,
    ) -> None:
        """The row of one control tick: the controller's output, the measurement, and the
        simulator's truth (contacts, sphere centres, the gripped ``centre``); ``q`` and
        ``tau`` as plain floats, ``kinetic`` the number of phalanges with kinetic friction, ``floor_fn`` the normal force
        between the item and the place box floor (truth) [N]."""
        fn_true, cf = _contact_summary(contacts)
        est = out.estimate
        est_x, est_z = est.pose.tolist()[:2] if est is not None else (math.nan, math.nan)
        self.add(spheres, (
            t, phase_index, out.fn_ref_n, meas.grip_force_n,
            fn_true, out.gqm,
            out.slip_raw[0], out.slip_raw[1], out.slip_filtered[0], out.slip_filtered[1],
            q[0], q[1], centre[0], centre[2],
            est_x, est_z,
            penetration_m, tau[0], tau[1], tau[2], tau[3], kinetic,
            q[2], q[3], q[4], q[5], out.mass_kg,
            *cf[0], *cf[1], floor_fn,
        ))

    def result(self, radii_m: np.ndarray) -> dict[str, np.ndarray]:
        """The series by field name, ``spheres_xz`` (rows, spheres, 2) and ``radii_m``."""
        self._flush()
        if self._blocks:
            buf = np.concatenate([b[0] for b in self._blocks])
            spheres = np.concatenate([b[1] for b in self._blocks])
        else:
            buf, spheres = np.empty((0, len(self.FIELDS))), np.empty((0, self.n_spheres, 2))
        out = {k: buf[:, j].copy() for j, k in enumerate(self.FIELDS)}
        out["spheres_xz"] = spheres
        out["radii_m"] = radii_m
        return out


def finger_contact_summary(contacts: list[TrueContact]) -> list[tuple[float, float, float, float]]:
    """Per finger: force-weighted contact point (x, z) and total contact force on the item
    (normal plus friction, world x, z) [m, N]; NaN without contact."""
    return _contact_summary(contacts)[1]


def _contact_summary(contacts: list[TrueContact]) -> tuple[float, list[tuple[float, float, float, float]]]:
    """The total normal force of all contacts [N] (``sum``'s order and start) and
    :func:`finger_contact_summary`, in one pass over the contacts (each finger's sums in
    contact order)."""
    fn_true = 0
    f1, f2 = [0.0] * 5, [0.0] * 5  # total normal force, its moments (x, z), force on the item (x, z)
    for c in contacts:
        fn = c.normal_force_n
        fn_true += fn
        phalanx = c.phalanx
        acc = f1 if phalanx.startswith("f1_") else f2 if phalanx.startswith("f2_") else None
        if acc is not None:
            n, p, fr = c.normal, c.point, c.friction_n
            acc[0] += fn
            acc[1] += fn * p[0]
            acc[2] += fn * p[2]
            acc[3] -= fn * n[0] + fr[0]
            acc[4] -= fn * n[2] + fr[2]
    out = []
    for total, px, pz, fx, fz in (f1, f2):
        if total <= 0:
            out.append((math.nan, math.nan, 0.0, 0.0))
        else:
            out.append((px / total, pz / total, fx, fz))
    return fn_true, out
