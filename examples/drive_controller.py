"""Drive a pick with ``sdh_control`` from your own code, the way an SDH driver would.

Every control tick: read a :class:`~sdh_control.measurement.Measurement` (joint encoders, the
arm's palm position, the four tactile pads), hand it to the pick sequence
(:class:`~sdh_control.sequencer.PickSequence`, which runs the phases and calls the
:class:`~sdh_control.grasp_controller.GraspController`), and send what it returns: the finger
torques to the hand, the palm set-point to the arm. The controller never sees the item's true
mass, friction or stiffness; the grasp pose comes from the hand's own dimensions (the URDF,
through ``HandModel.geometry()``) and the item's size as a vision system would report it.

Here the "hardware" is the pybullet simulator (``sim.physics.world`` + ``sim.physics.sensors``), wrapped in
:class:`StandInHardware`; replace its methods by your driver's calls. Everything the
controller does goes through ``sdh_control`` only.

Run: ``python examples/drive_controller.py`` (a whole pick and place, about 4 s of simulated
time: close, squeeze, load with its tugs and lift-off, transport to the place box, hold).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from sdh_control.config import ControllerConfig
from sdh_control.grasp_controller import GraspController
from sdh_control.grasp_pose import APPROACH_OPENING_RAD, grasp_pose
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel
from sdh_control.sequence_config import SequenceConfig
from sdh_control.sequencer import PickSequence, Status

DT = ControllerConfig().dt_s  # control period [s] (2 kHz, the default rate)
CENTRE = (0.0, 0.05)  # the item's centre (x, z) as a vision system would report it [m]
RADIUS = 0.05  # and its size [m]


class StandInHardware:
    """The simulated SDH on its arm carriage, with a nominal ball on the pick box floor."""

    def __init__(self, palm_xz: tuple[float, float], fingers: tuple[float, ...]) -> None:
        from sim.physics.builders import build_product
        from sim.physics.friction import FrictionModel, FrictionSwitch
        from sim.physics.products import get_product
        from sim.physics.sensors import PadSensors
        from sim.physics.world import World
        from sim.physics.world_config import WorldConfig

        ball = get_product("nominal_ball")
        self.world = World(WorldConfig(dt_s=DT), carriage_start=palm_xz, finger_start=fingers)
        item = build_product(self.world, ball, (0.0, ball.radius_m))
        self.sensors = PadSensors(self.world, item.radius_of)
        self.friction = FrictionSwitch(self.world, item.item_lateral, FrictionModel(1.0, 0.8))

    def read(self) -> Measurement:
        # real driver: joint encoders + velocities, the arm's palm position, the pad frames
        # (taxel pressures -> sdh_control.tactile.read_pad) sampled at the control rate
        meas, contacts, phalanx_states = self.sensors.measure()
        self.friction.update(contacts, phalanx_states)  # simulator only: static / kinetic friction
        return meas

    def command(self, tau_nm: np.ndarray, palm_setpoint) -> None:
        # real driver: finger torque (current) command to the SDH, palm set-point to the arm
        (pos, vel, _acc) = palm_setpoint
        self.world.set_carriage(pos, vel)
        self.world.set_finger_torques(tau_nm)
        self.world.step()  # real hardware: wait for the next control period

    def close(self) -> None:
        self.world.close()


def report(phase: str, meas: Measurement, out) -> None:
    ref = "  -- " if math.isnan(out.fn_ref_n) else f"{out.fn_ref_n:5.2f}"  # NaN before the squeeze
    gqm = "  --  " if math.isnan(out.gqm) else f"{out.gqm:.4f}"
    print(f"{phase:9s} ends t = {meas.time_s:5.3f} s  f_n,ref = {ref} N  measured = {meas.grip_force_n:5.2f} N  "
          f"GQM = {gqm}  mass estimate = {out.mass_kg:.3f} kg")


def main() -> int:
    model = HandModel()  # the shipped planar SDH URDF: dynamics and dimensions
    ctl = GraspController(model, ControllerConfig())  # the defaults: gamma 70, Kp 100, Kd 500, 2 kHz
    pose = grasp_pose(model.geometry(), RADIUS)
    palm = pose.palm_xz(CENTRE)  # where the arm's approach leaves the palm
    hw = StandInHardware(palm, pose.finger_angles(APPROACH_OPENING_RAD))
    # the pick up to the hold above the place box (place=False); with the default placing the
    # sequence goes on to lower, release, open and retreat (docs/library.md)
    sequence = PickSequence(ctl, palm, SequenceConfig(place=False))
    try:
        meas = hw.read()
        last = None  # the last tick that ran the controller, and its measurement
        while True:
            tick = sequence.step(meas)
            if last is not None and tick.phase is not last[0].phase:
                report(last[0].phase.value, last[1], last[0].output)
            if tick.status is Status.DONE:
                break
            if tick.status is not Status.RUNNING:  # LOST or NO_GRASP: stop the arm, open the hand
                print(f"{tick.reason} at t = {tick.lost_at_s:.3f} s")
                return 1
            hw.command(tick.output.tau_nm, tick.setpoint)
            last = (tick, meas)
            meas = hw.read()
        report(last[0].phase.value, last[1], last[0].output)
        out, meas = last[0].output, last[1]
        print(f"held: f_n,ref = {out.fn_ref_n:.2f} N, measured grip force = {meas.grip_force_n:.2f} N, "
              f"GQM = {out.gqm:.4f}, {sequence.tugs} tug(s)")
        return 0
    finally:
        hw.close()


if __name__ == "__main__":
    sys.exit(main())
