# The full 6-DOF PUMA 560: Robotics Toolbox for Python's DH.Puma560 (standard DH, SI
# units), which carries the consensus parameters of P. Corke and B. Armstrong-Helouvry,
# "A search for consensus among model parameters reported for the PUMA 560 robot",
# Proc. IEEE ICRA 1994, pp. 1608-1613; joint limits from Wang and Chen, IEEE Trans. RA
# 7(4) 1991. Read from roboticstoolbox-python 1.5.0, roboticstoolbox/models/DH/Puma560.py.
#
# RTB keeps the motor side: rotor inertia Jm, viscous B and Coulomb Tc = [Tc+, Tc-] at the
# motor, gear ratio G. pumactl takes the joint side, as RTB's own Link.friction and
# inertia refer them through the gearbox: armature = Jm G^2, viscous = B G^2, Coulomb
# forward = |G| Tc+, backward = -|G| Tc- (both positive: the torque opposes the motion).
# The values below are those products, rounded to 6 significant figures.
#
# RTB's base includes the 26.45 in pedestal (d1 = 0.67183 m). Link 1's mass is 0, as
# Armstrong found none (it does not enter tau1 once the inertia is about the link frame).
#
# consistency: lumped. These are identified and lumped values, not a mass distribution:
# link 1 has an inertia and no mass, and link 3's principal moments (0.0125, 0.066,
# 0.086 kg m^2) break the triangle inequality, the largest 0.0075 kg m^2 over the sum of
# the other two. No rigid body has them; the dynamics are still well defined (M is
# positive definite), and they are what RTB and the papers that use it simulate.
name: puma560_6dof
convention: standard
consistency: lumped
source: Corke and Armstrong-Helouvry, ICRA 1994, as Robotics Toolbox for Python 1.5.0 carries them
links:
  - name: joint1
    a: 0
    alpha: 1.5707963267948966
    d: 0.67183
    mass: 0
    com: [0, 0, 0]
    inertia: [0, 0.35, 0, 0, 0, 0]
    armature: 0.78403
    viscous: 5.80182
    coulomb: [24.7314, 27.2358]
    limits: [-2.792526803190927, 2.792526803190927]
  - name: joint2
    a: 0.4318
    alpha: 0
    d: 0
    mass: 17.4
    com: [-0.3638, 0.006, 0.2275]
    inertia: [0.13, 0.524, 0.539, 0, 0, 0]
    armature: 2.32481
    viscous: 9.49687
    coulomb: [13.5847, 7.65486]
    limits: [-0.7853981633974483, 3.9269908169872414]
  - name: joint3
    a: 0.0203
    alpha: -1.5707963267948966
    d: 0.15005
    mass: 4.8
    com: [-0.0203, -0.0141, 0.07]
    inertia: [0.066, 0.086, 0.0125, 0, 0, 0]
    armature: 0.576873
    viscous: 3.98043
    coulomb: [7.08923, 5.63916]
    limits: [-3.9269908169872414, 0.7853981633974483]
  - name: joint4
    a: 0
    alpha: 1.5707963267948966
    d: 0.4318
    mass: 0.82
    com: [0, 0.019, 0]
    inertia: [0.0018, 0.0013, 0.0018, 0, 0, 0]
    armature: 0.190791
    viscous: 0.411645
    coulomb: [0.851608, 1.28502]
    limits: [-1.9198621771937625, 2.9670597283903604]
  - name: joint5
    a: 0
    alpha: -1.5707963267948966
    d: 0
    mass: 0.34
    com: [0, 0, 0]
    inertia: [0.0003, 0.0004, 0.0003, 0, 0, 0]
    armature: 0.170706
    viscous: 0.427283
    coulomb: [0.666007, 1.04288]
    limits: [-1.7453292519943295, 1.7453292519943295]
  - name: joint6
    a: 0
    alpha: 0
    d: 0
    mass: 0.09
    com: [0, 0, 0.032]
    inertia: [0.00015, 0.00015, 4e-05, 0, 0, 0]
    armature: 0.194065
    viscous: 0.215823
    coulomb: [0.303677, 0.805203]
    limits: [-4.642575810304916, 4.642575810304916]
