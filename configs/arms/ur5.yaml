# The UR5 (Universal Robots' DH, masses and centres of mass; cylinder inertias: pumactl
# arm ur5, docs/arms.md) under the boundary-layer SMC: a move of every joint from the
# stretched-out pose. No armature: the maker publishes none, so the wrist's inertia is
# its links' alone (M's diagonal at the start: 0.017, 0.0042 and 0.00013 kg m^2 for
# joints 4 to 6), and at 1 kHz a gain A on s is stable only while A / M dt stays under
# about 1: joint 6 takes A = 0.02 N m s/rad.
name: ur5
plant:
  arm: ur5
trajectory:
  type: quintic
  start: [0, -1.2, 1.2, 0, 0, 0]
  final: [0.8, -0.6, 0.6, -0.5, 0.6, 0.8]
  duration: 2.0
controller:
  type: boundary_layer
  lambda: [8, 8, 8, 10, 10, 10]
  K: [10, 10, 5, 0.5, 0.1, 0.01]
  A: [20, 20, 10, 2, 0.5, 0.02]
  phi: [0.2, 0.2, 0.2, 0.2, 0.2, 0.2]
sim:
  duration: 4.0
