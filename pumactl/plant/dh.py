"""A serial arm from a Denavit-Hartenberg table in YAML, as Robotics Toolbox users hold
their arms; and a chain written back as a URDF (how it is checked against Pinocchio).

The file::

    name: puma560
    convention: standard        # standard (Paul, RTB's DHRobot) or modified (Craig)
    consistency: strict         # or lumped: identified inertias that no body has
    source: where the numbers come from
    links:                      # root to tip, one per moving joint
      - type: revolute          # or prismatic
        a: 0.0                  # m
        alpha: 1.5707963267948966  # rad
        d: 0.6718               # m (a prismatic joint's offset)
        offset: 0.0             # rad added to q (a prismatic joint's theta)
        mass: 17.4              # kg
        com: [-0.3638, 0.006, 0.2275]   # m, in the link's DH frame
        inertia: [0.13, 0.524, 0.539, 0, 0, 0]   # kg m^2 about the COM: xx yy zz xy yz xz
        armature: 0.0           # kg m^2, reflected rotor inertia (optional)
        viscous: 0.0            # N m s/rad (optional)
        coulomb: [0.0, 0.0]     # N m forward, backward (optional; one number: both)
        limits: [-2.8, 2.8]     # rad or m (optional)

In the standard convention link ``i``'s frame is ``Rz(theta) Tz(d) Tx(a) Rx(alpha)``
after link ``i - 1``'s; in the modified, ``Rx(alpha) Tx(a) Rz(theta) Tz(d)``, with ``a``
and ``alpha`` the previous link's. ``com`` and ``inertia`` are in the link's own frame,
as RTB takes them.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from pumactl.plant.chain import PRISMATIC, REVOLUTE, Chain, Joint, JointFriction
from pumactl.plant.spatial import Inertial, rotation_about, rpy_matrix
from pumactl.plant.urdf import CONSISTENCY, inertia_problem
from pumactl.spec.errors import PumactlError

X, Z = np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])
LINK_KEYS = {"type", "a", "alpha", "d", "offset", "mass", "com", "inertia", "armature",
             "viscous", "coulomb", "limits", "name"}


class DhError(PumactlError):
    """A DH table the chain cannot be built from (one line: file, key, problem)."""


def _rx(a: float) -> np.ndarray:
    return rotation_about(X, np.asarray(a))


def _rz(a: float) -> np.ndarray:
    return rotation_about(Z, np.asarray(a))


def from_dh(table: dict | str | Path, *, source: str | None = None, locked=(),
            coulomb_velocity: float = 1e-3) -> Chain:
    """The serial chain of a DH table: a mapping as the module docstring shows, or the
    YAML file holding one.

    Raises
    ------
    DhError
        One line: the file, the key (``links[2].inertia``) and the problem.
    """
    if not isinstance(table, dict):
        from pumactl.spec import read_yaml

        source = source or str(table)
        table = read_yaml(Path(table))
    source = source or "<dh table>"
    if not isinstance(table, dict) or not isinstance(table.get("links"), list) \
            or not table["links"]:
        raise DhError(f"{source}: links: a list of at least one link is needed")
    unknown = set(table) - {"name", "convention", "source", "links", "base", "consistency"}
    if unknown:
        raise DhError(f"{source}: {sorted(unknown)[0]}: unknown key; one of name, "
                      "convention, source, base, consistency, links")
    consistency = table.get("consistency", "strict")
    if consistency not in CONSISTENCY:
        raise DhError(f"{source}: consistency: {consistency!r} is not strict or lumped")
    convention = table.get("convention", "standard")
    if convention not in ("standard", "modified"):
        raise DhError(f"{source}: convention: {convention!r} is not standard or modified")
    locked = dict.fromkeys(locked, 0.0) if not isinstance(locked, dict) else dict(locked)
    base = table.get("base") or {}
    pre_rot = rpy_matrix(_vector(base.get("rpy", [0, 0, 0]), 3, f"{source}: base.rpy"))
    pre_trans = _vector(base.get("xyz", [0, 0, 0]), 3, f"{source}: base.xyz")
    joints, frictions = [], []
    for i, link in enumerate(table["links"]):
        where = f"{source}: links[{i}]"
        if not isinstance(link, dict):
            raise DhError(f"{where}: a mapping of a, alpha, d, offset, mass, com, inertia")
        bad = set(link) - LINK_KEYS
        if bad:
            raise DhError(f"{where}.{sorted(bad)[0]}: unknown key; one of "
                          f"{', '.join(sorted(LINK_KEYS))}")
        kind = link.get("type", REVOLUTE)
        if kind not in (REVOLUTE, PRISMATIC):
            raise DhError(f"{where}.type: {kind!r} is not revolute or prismatic")
        a, alpha, d, offset = (_number(link.get(k, 0.0), f"{where}.{k}")
                               for k in ("a", "alpha", "d", "offset"))
        mass = _number(link.get("mass", 0.0), f"{where}.mass")
        com = _vector(link.get("com", [0, 0, 0]), 3, f"{where}.com")
        xx, yy, zz, xy, yz, xz = _vector(link.get("inertia", [0] * 6), 6, f"{where}.inertia")
        tensor = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
        problem = inertia_problem(mass, tensor, consistency)
        if problem:
            raise DhError(f"{where}.{'mass' if 'mass' in problem else 'inertia'}: {problem}")
        name = str(link.get("name", f"joint{i + 1}"))
        # the joint's frame in the previous body's, the motion, then the link's DH frame
        # in the moved body's (standard only: the modified frame is the moved body's)
        if convention == "standard":
            if kind == REVOLUTE:
                j_rot, j_trans = pre_rot @ _rz(offset), pre_trans
                post_rot, post_trans = _rx(alpha), np.array([a, 0.0, d])
            else:
                j_rot, j_trans = pre_rot @ _rz(offset), pre_trans + pre_rot @ (Z * d)
                post_rot, post_trans = _rx(alpha), np.array([a, 0.0, 0.0])
        else:
            j_rot = pre_rot @ _rx(alpha)
            j_trans = pre_trans + pre_rot @ np.array([a, 0.0, 0.0])
            j_trans = j_trans + j_rot @ (Z * d)  # d along the new z (commutes with Rz)
            j_rot = j_rot @ _rz(offset)
            post_rot, post_trans = np.eye(3), np.zeros(3)
        body = Inertial(mass, com, tensor).moved(post_rot, post_trans)
        limits = link.get("limits")
        lo, hi = _vector(limits, 2, f"{where}.limits") if limits is not None else \
            (-np.inf, np.inf)
        coulomb = link.get("coulomb", 0.0)
        fwd, bwd = (_vector(coulomb, 2, f"{where}.coulomb") if isinstance(coulomb, list)
                    else (_number(coulomb, f"{where}.coulomb"),) * 2)
        extra = [_number(link.get(k, 0.0), f"{where}.{k}") for k in ("armature", "viscous")]
        if min(*extra, fwd, bwd) < 0:
            raise DhError(f"{where}: armature, viscous and coulomb must not be negative")
        if name in locked:  # held still: the body joins the one before (or the base)
            at = float(locked[name])
            move_rot = _rz(at) if kind == REVOLUTE else np.eye(3)
            move_trans = np.zeros(3) if kind == REVOLUTE else Z * at
            frame_rot, frame_trans = j_rot @ move_rot, j_trans + j_rot @ move_trans
            if joints:
                prev = joints[-1]
                joints[-1] = Joint(prev.name, prev.kind, prev.origin_rotation,
                                   prev.origin_translation, prev.axis,
                                   prev.body.plus(body.moved(frame_rot, frame_trans)),
                                   prev.limits)
            pre_rot, pre_trans = frame_rot @ post_rot, frame_rot @ post_trans + frame_trans
            continue
        joints.append(Joint(name, kind, j_rot, j_trans, Z, body, (float(lo), float(hi))))
        frictions.append((extra[0], extra[1], fwd, bwd))
        pre_rot, pre_trans = post_rot, post_trans
    unknown = set(locked) - {str(link.get("name", f"joint{i + 1}"))
                             for i, link in enumerate(table["links"])}
    if unknown:
        raise DhError(f"{source}: locked: no joint named {', '.join(sorted(unknown))}")
    f = np.array(frictions, dtype=float).reshape(-1, 4)
    return Chain(joints, JointFriction(f[:, 0], f[:, 1], f[:, 2], f[:, 3]), coulomb_velocity,
                 name=str(table.get("name", source)), consistency=consistency)


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)) \
            or not math.isfinite(value):
        raise DhError(f"{where}: {value!r} is not a finite number")
    return float(value)


def _vector(value, n: int, where: str) -> np.ndarray:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        got = f"{len(value)} values" if isinstance(value, (list, tuple)) else repr(value)
        raise DhError(f"{where}: a list of {n} numbers is needed, got {got}")
    return np.array([_number(v, where) for v in value])


def rpy_of(rot: np.ndarray) -> np.ndarray:
    """URDF's roll, pitch, yaw of a rotation matrix (the inverse of ``rpy_matrix``)."""
    pitch = math.atan2(-rot[2, 0], math.hypot(rot[0, 0], rot[1, 0]))
    if abs(math.cos(pitch)) < 1e-9:  # gimbal lock: roll absorbs yaw
        return np.array([math.atan2(-rot[1, 2], rot[1, 1]), pitch, 0.0])
    return np.array([math.atan2(rot[2, 1], rot[2, 2]), pitch,
                     math.atan2(rot[1, 0], rot[0, 0])])


def to_urdf(chain: Chain) -> str:
    """The chain as a URDF (revolute and prismatic joints, wide limits): what
    Pinocchio reads to check the dynamics against, and how a DH arm can leave pumactl."""
    def fmt(v) -> str:
        return " ".join(repr(float(x)) for x in v)

    lines = [f'<robot name="{chain.name}">', '  <link name="base"/>']
    parent = "base"
    for i, j in enumerate(chain.joints):
        link = f"link{i + 1}"
        b = j.body
        t = b.inertia.astype(float).tolist()
        lines += [f'  <link name="{link}">', "    <inertial>",
                  f'      <origin xyz="{fmt(b.com)}" rpy="0 0 0"/>',
                  f'      <mass value="{float(b.mass)!r}"/>',
                  f'      <inertia ixx="{t[0][0]!r}" ixy="{t[0][1]!r}" ixz="{t[0][2]!r}" '
                  f'iyy="{t[1][1]!r}" iyz="{t[1][2]!r}" izz="{t[2][2]!r}"/>',
                  "    </inertial>", "  </link>"]
        lo, hi = (float(x) if math.isfinite(x) else (-1e3 if x < 0 else 1e3)
                  for x in j.limits)
        lines += [f'  <joint name="{j.name}" type="{j.kind}">',
                  f'    <parent link="{parent}"/>', f'    <child link="{link}"/>',
                  f'    <origin xyz="{fmt(j.origin_translation)}" '
                  f'rpy="{fmt(rpy_of(j.origin_rotation))}"/>',
                  f'    <axis xyz="{fmt(j.axis)}"/>',
                  f'    <limit lower="{lo!r}" upper="{hi!r}" effort="1000" velocity="100"/>',
                  "  </joint>"]
        parent = link
    return "\n".join([*lines, "</robot>"]) + "\n"
