"""The PUMA 560's joints 1 to 3 as a URDF, for the peers of ``benchmarks/peers.py``.

MuJoCo and Pinocchio both read it, so the two peers step the same arm. It is as close
to the plant of pumactl as a rigid-body model allows, and it is not the same plant:

- **kinematics and link inertias**: Corke and Armstrong-Helouvry's consensus PUMA 560
  (standard DH; "A search for consensus among model parameters reported for the PUMA
  560 robot", ICRA 1994), links 1 to 3 as Robotics Toolbox's ``Puma560`` gives them:
  masses 0, 17.4, 4.8 kg, centres of mass and principal inertias in each link frame;
- **motor inertia**: AKB's Im1..Im3 (1.14, 4.71, 0.827 kg m^2) as each joint's
  armature, as pumactl's plant has them on M's diagonal;
- **what differs**: pumactl's plant is AKB's lumped model (23 inertial and 5 gravity
  constants, the wrist's mass folded into them); here the wrist (links 4 to 6, 1.25 kg)
  is left out, link 1 is a disc of 1 g with Corke's 0.35 kg m^2 about its axis (the
  consensus gives it no mass), and the frames are standard DH, not AKB's modified DH,
  so q2 = q3 = 0 is another pose; link 3's smallest principal inertia is raised from
  Corke's 0.0125 to 0.020 kg m^2, the least that makes the three a physical body
  (A + B >= C), which MuJoCo checks. The cost per step does not depend on these values.
"""

from __future__ import annotations

import numpy as np

# a, d, alpha (standard DH), mass, centre of mass (link frame), principal inertia
LINKS = [
    (0.0, 0.672, np.pi / 2, 1e-3, (0.0, 0.0, 0.0), (0.175, 0.35, 0.175)),
    (0.4318, 0.0, 0.0, 17.4, (-0.3638, 0.006, 0.2275), (0.13, 0.524, 0.539)),
    (0.0203, 0.15005, -np.pi / 2, 4.8, (-0.0203, -0.0141, 0.070), (0.066, 0.086, 0.020)),
]
ARMATURE = np.array([1.14, 4.71, 0.827])  # AKB Im1..Im3, kg m^2


def urdf() -> str:
    """The arm: per joint a revolute joint about the previous DH frame's z, then a fixed
    joint Tz(d) Tx(a) Rx(alpha) to the link's own DH frame, which holds its inertia."""
    parts = ['<robot name="puma560_j123">', '<link name="base"/>']
    parent = "base"
    for i, (a, d, alpha, m, com, inertia) in enumerate(LINKS, start=1):
        ixx, iyy, izz = inertia
        parts += [
            f'<link name="rotor{i}"/>',
            f'<joint name="q{i}" type="revolute"><parent link="{parent}"/>'
            f'<child link="rotor{i}"/><axis xyz="0 0 1"/>'
            '<limit lower="-6.3" upper="6.3" effort="1000" velocity="100"/></joint>',
            f'<link name="link{i}"><inertial><origin xyz="{com[0]} {com[1]} {com[2]}"/>'
            f'<mass value="{m}"/><inertia ixx="{ixx}" iyy="{iyy}" izz="{izz}" ixy="0" '
            'ixz="0" iyz="0"/></inertial></link>',
            f'<joint name="dh{i}" type="fixed"><parent link="rotor{i}"/>'
            f'<child link="link{i}"/><origin xyz="{a} 0 {d}" rpy="{alpha} 0 0"/></joint>',
        ]
        parent = f"link{i}"
    parts.append("</robot>")
    return "\n".join(parts)


def mujoco_model(timestep: float = 1e-3):
    """The arm in MuJoCo, RK4 at ``timestep``, driven through ``qfrc_applied``."""
    import mujoco

    model = mujoco.MjModel.from_xml_string(urdf())
    model.opt.timestep = timestep
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_RK4
    model.dof_armature[:] = ARMATURE
    model.dof_damping[:] = 0.0
    model.jnt_limited[:] = 0
    return model


def pinocchio_model():
    """The arm in Pinocchio (fixed joints merged), with the armature."""
    import pinocchio as pin

    model = pin.buildModelFromXML(urdf())
    model.armature = ARMATURE.copy()
    return model
