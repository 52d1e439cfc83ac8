"""The 6-DOF PUMA 560 for the peers of ``benchmarks/peers.py --arm``: pumactl's shipped
arm (``pumactl arm puma560_6dof``) written as a URDF (``pumactl.plant.dh.to_urdf``),
read by Pinocchio and by MuJoCo, with the arm's armature.

What differs from pumactl's plant, for MuJoCo's compiler and for the same arm on both
peers: link 1 gets 1 g and Corke's 0.35 kg m^2 split as a disc (0.175, 0.35, 0.175)
(the consensus gives it an inertia and no mass, which MuJoCo refuses), and link 3's
smallest principal inertia is raised from 0.0125 to 0.020 kg m^2, the least that
makes the three a physical body (A + B >= C). The peers run without friction. The
cost per step does not depend on these values.
"""

from __future__ import annotations

import numpy as np

from pumactl.plant import arm_path, from_dh
from pumactl.plant.chain import Chain, Inertial, Joint
from pumactl.plant.dh import to_urdf


def physical_chain() -> Chain:
    """The shipped 6-DOF PUMA with links 1 and 3 made physical (the docstring)."""
    chain = from_dh(arm_path("puma560_6dof"))
    joints = list(chain.joints)

    def with_inertia(i: int, mass: float, principal_in_frame: np.ndarray) -> None:
        j = joints[i]
        b = j.body
        joints[i] = Joint(j.name, j.kind, j.origin_rotation, j.origin_translation, j.axis,
                          Inertial(mass, b.com, principal_in_frame), j.limits)

    # link 1: its 0.35 kg m^2 is about the joint axis; keep it there, make it a disc
    axis_inertia = joints[0].body.inertia
    disc = axis_inertia + 0.5 * (np.trace(axis_inertia) * np.eye(3) - axis_inertia)
    with_inertia(0, 1e-3, disc)
    # link 3: the same tensor with its smallest principal moment raised to 0.020
    vals, vecs = np.linalg.eigh(joints[2].body.inertia)
    vals[0] = 0.020
    with_inertia(2, joints[2].body.mass, vecs @ np.diag(vals) @ vecs.T)
    return Chain(joints, chain.friction, chain.coulomb_velocity, name="puma560_6dof")


def pinocchio_model():
    import pinocchio as pin

    chain = physical_chain()
    model = pin.buildModelFromXML(to_urdf(chain))
    model.armature = chain.friction.armature.copy()
    return model


def mujoco_model(timestep: float = 1e-3):
    import mujoco

    chain = physical_chain()
    model = mujoco.MjModel.from_xml_string(to_urdf(chain))
    model.opt.timestep = timestep
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.opt.gravity[:] = (0.0, 0.0, -9.81)
    model.dof_armature[:] = chain.friction.armature
    model.dof_damping[:] = 0.0
    return model
