# The UR5 (Universal Robots, CB series): standard DH parameters, link masses and centres
# of mass as Universal Robots publishes them ("DH parameters for calculations of
# kinematics and dynamics", Universal Robots support article; the same numbers as
# ros-industrial/universal_robot, ur_description/config/ur5/physical_parameters.yaml).
#
# Universal Robots publishes no inertia tensors. Each link's is a solid cylinder about
# its centre of mass, with the radius and length ROS-Industrial's ur_description uses
# (the forearm's length, which it omits, is |a3| = 0.39225 m): axial 1/2 m r^2,
# transverse m (3 r^2 + h^2) / 12, the axis along the link (y of DH frame 1, the
# shoulder's housing about joint 1; x of frames 2 and 3, the upper arm and forearm; z of
# frames 4 to 6, the wrist housings). An approximation, stated: the mass, centre of mass
# and kinematics are the maker's, the inertias are not. No armature or friction: the
# maker publishes none.
name: ur5
convention: standard
source: Universal Robots' published DH, mass and centre-of-mass data; cylinder inertias after ROS-Industrial ur_description
links:
  - name: joint1
    a: 0
    alpha: 1.5707963267948966
    d: 0.089159
    mass: 3.7
    com: [0, -0.02561, 0.00193]
    inertia: [0.0102675, 0.00666, 0.0102675, 0, 0, 0]
    limits: [-6.283185307179586, 6.283185307179586]
  - name: joint2
    a: -0.425
    alpha: 0
    d: 0
    mass: 8.393
    com: [0.2125, 0, 0.11336]
    inertia: [0.0151074, 0.226891, 0.226891, 0, 0, 0]
    limits: [-6.283185307179586, 6.283185307179586]
  - name: joint3
    a: -0.39225
    alpha: 0
    d: 0
    mass: 2.275
    com: [0.15, 0, 0.0265]
    inertia: [0.004095, 0.0312168, 0.0312168, 0, 0, 0]
    limits: [-6.283185307179586, 6.283185307179586]
  - name: joint4
    a: 0
    alpha: 1.5707963267948966
    d: 0.10915
    mass: 1.219
    com: [0, -0.0018, 0.01634]
    inertia: [0.0025599, 0.0025599, 0.0021942, 0, 0, 0]
    limits: [-6.283185307179586, 6.283185307179586]
  - name: joint5
    a: 0
    alpha: -1.5707963267948966
    d: 0.09465
    mass: 1.219
    com: [0, 0.0018, 0.01634]
    inertia: [0.0025599, 0.0025599, 0.0021942, 0, 0, 0]
    limits: [-6.283185307179586, 6.283185307179586]
  - name: joint6
    a: 0
    alpha: 0
    d: 0.0823
    mass: 0.1879
    com: [0, 0, -0.001159]
    inertia: [8.46959e-05, 8.46959e-05, 0.000132117, 0, 0, 0]
    limits: [-6.283185307179586, 6.283185307179586]
