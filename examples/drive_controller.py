"""Drive ``sdh_control.GraspController`` from your own code, the way an SDH driver would.

Every control tick: read a :class:`~sdh_control.measurement.Measurement` (joint encoders, the
arm's palm position, the four tactile pads), ask the controller for finger torques, send them.
The controller never sees the item's true mass, friction or stiffness.

Here the "hardware" is the pybullet simulator (``sim.world`` + ``sim.sensors``), wrapped in
:class:`StandInHardware`; replace its three methods by your driver's calls. Everything the
controller does goes through ``sdh_control`` only.

Run: ``python examples/drive_controller.py`` (about 2 s of simulated time).
"""

from __future__ import annotations

import math
import sys

import numpy as np

from sdh_control.config import ControllerConfig
from sdh_control.grasp_controller import GraspController
from sdh_control.measurement import Measurement
from sdh_control.model import HandModel, PadPoint
from sdh_control.trajectory import Hold, PalmTrajectory, synchronised_segment

DT = 0.0005  # control period [s] (2 kHz)
RADIUS = 0.05  # the item's size as a vision system would report it [m]


class StandInHardware:
    """The simulated SDH on its arm carriage, with a nominal ball on the pick box floor."""

    def __init__(self, palm_xz: tuple[float, float], fingers: tuple[float, ...]) -> None:
        from sim.builders import build_product
        from sim.friction import FrictionModel, FrictionSwitch
        from sim.products import get_product
        from sim.sensors import PadSensors
        from sim.world import World, WorldConfig

        ball = get_product("nominal_ball")
        self.world = World(WorldConfig(dt_s=DT), carriage_start=palm_xz, finger_start=fingers)
        item = build_product(self.world, ball, (0.0, ball.radius_m))
        self.sensors = PadSensors(self.world, item.radius_of)
        self.friction = FrictionSwitch(self.world, item.item_lateral, FrictionModel(1.0, 0.8))

    def read(self) -> Measurement:
        # real driver: joint encoders + velocities, the arm's palm position, the pad frames
        # (taxel pressures -> sdh_control.tactile.read_pad) sampled at the control rate
        meas, contacts = self.sensors.measure()
        self.friction.update(contacts, self.sensors.phalanx_states)  # simulator only: static / kinetic friction
        return meas

    def command(self, tau_nm: np.ndarray, palm_setpoint) -> None:
        # real driver: finger torque (current) command to the SDH, palm set-point to the arm
        (pos, vel, _acc) = palm_setpoint
        self.world.set_carriage(pos, vel)
        self.world.set_finger_torques(tau_nm)
        self.world.step()  # real hardware: wait for the next control period

    def close(self) -> None:
        self.world.close()


def approach_pose(model: HandModel, centre_xz: tuple[float, float], radius: float) -> tuple[tuple[float, float], tuple[float, ...]]:
    """Palm position and open finger angles around a ball (what the arm's approach delivers):
    the distal phalanges vertical, touching the ball's equator once closed; 0.25 rad open."""
    a, c, e = 0.02858, 0.0865, 0.01283  # SDH geometry [m] (docs/model.md)
    theta = math.asin((a - e - radius) / c)  # proximal angle at which the pads touch
    model.update(model.configuration((0.0, 0.0), np.array([theta, -theta, theta, -theta])))
    pad_z = model.pad_point_world(PadPoint("f1_distal_pad", 0.021))[2]  # palm at z = 0
    t_open = theta - 0.25
    return (centre_xz[0], centre_xz[1] - pad_z), (t_open, -t_open, t_open, -t_open)


def report(phase: str, meas: Measurement, out) -> None:
    ref = "  -- " if math.isnan(out.fn_ref_n) else f"{out.fn_ref_n:5.2f}"  # NaN while closing
    gqm = "  --  " if math.isnan(out.gqm) else f"{out.gqm:.4f}"
    print(f"{phase:8s} t = {meas.time_s:5.3f} s  f_n,ref = {ref} N  measured = {meas.grip_force_n:5.2f} N  "
          f"GQM = {gqm}  mass estimate = {out.mass_kg:.3f} kg")


def main() -> int:
    model = HandModel()
    ctl = GraspController(model, ControllerConfig(rate_hz=1.0 / DT))  # defaults: gamma 70, Kp 100, Kd 500
    palm, fingers = approach_pose(model, (0.0, RADIUS), RADIUS)
    hw = StandInHardware(palm, fingers)
    at_rest = (palm, (0.0, 0.0), (0.0, 0.0))
    try:
        # 1. close until both fingers feel the ball
        while True:
            meas = hw.read()
            out, touching = ctl.close(meas)
            if touching and ctl.start_grasp(meas):
                break
            if meas.time_s > 1.5:
                print("the fingers closed without feeling the item")
                return 1
            hw.command(out.tau_nm, at_rest)
        report("closed", meas, out)
        # 2. squeeze: the reference ramps from the contact force to fn_init in 0.15 s
        t0 = meas.time_s
        while meas.time_s - t0 < 0.3:
            out = ctl.grasp(meas, at_rest, "squeeze", ramp=(meas.time_s - t0) / 0.15)
            hw.command(out.tau_nm, at_rest)
            meas = hw.read()
        report("squeeze", meas, out)
        # 3. load: lift 20 mm slowly; extremum seeking probes while the palm moves
        top = (palm[0], palm[1] + 0.02)
        lift = synchronised_segment(palm, top, a_path=0.5, v_path=0.05)
        t0 = meas.time_s
        plan = PalmTrajectory(phases=((t0, lift), (t0 + lift.duration, Hold(top, 0.4))))
        while meas.time_s < t0 + lift.duration + 0.1:
            sp = plan.sample(meas.time_s)
            out = ctl.grasp(meas, sp, "load", probing=meas.time_s < t0 + lift.duration)
            hw.command(out.tau_nm, sp)
            meas = hw.read()
        report("load", meas, out)
        # 4. move: hold in the air (a transport would feed the arm's path here)
        t1 = meas.time_s
        while meas.time_s < t1 + 0.3:
            sp = plan.sample(meas.time_s)
            out = ctl.grasp(meas, sp, "move")
            if not (meas.finger_in_contact(1) and meas.finger_in_contact(2)):
                print(f"lost the item at t = {meas.time_s:.3f} s")
                return 1
            hw.command(out.tau_nm, sp)
            meas = hw.read()
        report("move", meas, out)
        print(f"held: f_n,ref = {out.fn_ref_n:.2f} N, measured grip force = {meas.grip_force_n:.2f} N, "
              f"GQM = {out.gqm:.4f}")
        return 0
    finally:
        hw.close()


if __name__ == "__main__":
    sys.exit(main())
