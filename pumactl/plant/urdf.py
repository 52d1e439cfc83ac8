"""A serial arm from a URDF file: the chain from its root link to its one tip.

Read: ``link/inertial`` (``origin`` xyz and rpy, ``mass``, the full ``inertia``
tensor), and ``joint`` of type revolute, continuous, prismatic or fixed (``origin``,
``axis``, ``parent``, ``child``, ``limit``, ``dynamics damping friction``). Fixed joints
are merged into their parent body, as are joints the caller locks. Refused, in one line
naming the file, the element and its line: a tree (a link with two child joints), a loop
(a link that is the child of two joints), a floating or planar joint, an unknown joint
type, a negative mass, an inertia tensor that is not positive definite or breaks the
triangle inequality, and a moving joint whose body and everything after it carry no
inertia (M would be singular).

``dynamics damping`` is read as viscous friction and ``friction`` as a symmetric Coulomb
level; the YAML beside the URDF may override both and adds what URDF lacks (armature,
a Coulomb level per direction): :func:`from_urdf`'s keywords.
"""

from __future__ import annotations

import math
import xml.parsers.expat
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pumactl.plant.chain import PRISMATIC, REVOLUTE, Chain, Joint, JointFriction
from pumactl.plant.spatial import Inertial, rotation_about, rpy_matrix
from pumactl.spec.errors import PumactlError

KINDS = {"revolute": REVOLUTE, "continuous": REVOLUTE, "prismatic": PRISMATIC,
         "fixed": "fixed"}
REFUSED_KINDS = ("floating", "planar")


class UrdfError(PumactlError):
    """A URDF the chain cannot be built from: one line, file, element and line."""


@dataclass
class Element:
    """One XML element with the line it starts on."""

    tag: str
    attrib: dict[str, str]
    line: int
    children: list[Element] = field(default_factory=list)

    def find(self, tag: str) -> Element | None:
        return next((c for c in self.children if c.tag == tag), None)

    def findall(self, tag: str) -> list[Element]:
        return [c for c in self.children if c.tag == tag]


def parse(text: str | bytes, source: str) -> Element:
    """The XML tree of ``text`` with line numbers (expat; no entity expansion)."""
    parser = xml.parsers.expat.ParserCreate()
    stack: list[Element] = []
    root: list[Element] = []

    def start(tag, attrib):
        el = Element(tag, dict(attrib), parser.CurrentLineNumber)
        (stack[-1].children if stack else root).append(el)
        stack.append(el)

    def end(_tag):
        stack.pop()

    def refuse_entities(*_args):
        raise UrdfError(f"{source}: line {parser.CurrentLineNumber}: entity declarations "
                        "are not read")

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    parser.EntityDeclHandler = refuse_entities
    try:
        parser.Parse(text, True)
    except xml.parsers.expat.ExpatError as err:
        why = xml.parsers.expat.errors.messages[err.code]
        raise UrdfError(f"{source}: line {err.lineno}: not XML ({why})") from None
    if not root or root[0].tag != "robot":
        raise UrdfError(f"{source}: the root element is not <robot>")
    return root[0]


class _Reader:
    def __init__(self, source: str, consistency: str = "strict"):
        self.source = source
        self.consistency = consistency

    def fail(self, el: Element, problem: str) -> UrdfError:
        name = el.attrib.get("name")
        what = f"<{el.tag} name=\"{name}\">" if name else f"<{el.tag}>"
        return UrdfError(f"{self.source}: line {el.line}: {what}: {problem}")

    def numbers(self, el: Element, key: str, count: int, default: str | None = None):
        text = el.attrib.get(key, default)
        if text is None:
            raise self.fail(el, f"{key} is missing")
        try:
            values = [float(x) for x in text.split()]
        except ValueError:
            raise self.fail(el, f"{key}={text!r} is not {count} numbers") from None
        if len(values) != count or not all(math.isfinite(v) for v in values):
            raise self.fail(el, f"{key}={text!r} is not {count} finite numbers")
        return np.array(values)

    def number(self, el: Element, key: str, default: float | None = None) -> float:
        return float(self.numbers(el, key, 1, None if default is None else str(default))[0])

    def origin(self, parent: Element) -> tuple[np.ndarray, np.ndarray]:
        o = parent.find("origin")
        if o is None:
            return np.eye(3), np.zeros(3)
        return rpy_matrix(self.numbers(o, "rpy", 3, "0 0 0")), self.numbers(o, "xyz", 3,
                                                                           "0 0 0")

    def inertial(self, link: Element) -> tuple[Inertial, Element | None]:
        el = link.find("inertial")
        if el is None:
            return Inertial.none(), None
        mass_el = el.find("mass")
        if mass_el is None:
            raise self.fail(el, "has no <mass>")
        mass = self.number(mass_el, "value")
        if mass < 0:
            raise self.fail(mass_el, f"negative mass {mass:g} kg")
        rot, com = self.origin(el)
        i_el = el.find("inertia")
        if i_el is None:
            raise self.fail(el, "has no <inertia>")
        k = {name: self.number(i_el, name, 0.0) for name in
             ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        tensor = np.array([[k["ixx"], k["ixy"], k["ixz"]], [k["ixy"], k["iyy"], k["iyz"]],
                           [k["ixz"], k["iyz"], k["izz"]]])
        problem = inertia_problem(mass, tensor, self.consistency)
        if problem:
            raise self.fail(i_el, problem)
        return Inertial(mass, com, rot @ tensor @ rot.T), el


CONSISTENCY = ("strict", "lumped")


def inertia_problem(mass: float, tensor: np.ndarray, consistency: str = "strict") -> str | None:
    """Why (mass, inertia about the centre of mass) is not a physical rigid body, or
    None: the mass is positive, the tensor symmetric positive definite, and its
    principal moments obey the triangle inequality (each at most the sum of the
    other two).

    A massless body may carry a positive semi-definite tensor: a lumped inertia, as
    Robotics Toolbox's PUMA 560 gives its link 1 (0.35 kg m^2 about the joint axis and
    no mass), which no mass distribution has but the dynamics are well defined with.

    ``consistency="lumped"`` drops the triangle inequality: for identified or lumped
    parameters that no mass distribution has (Robotics Toolbox's PUMA 560 link 3:
    principal moments 0.0125, 0.066 and 0.086 kg m^2, the largest 0.0075 over the sum
    of the other two), still positive definite.
    """
    if mass < 0:
        return f"negative mass {mass:g} kg"
    if mass == 0 and not np.any(tensor):
        return None
    moments = np.linalg.eigvalsh(0.5 * (tensor + tensor.T))
    if mass == 0:
        if moments[0] < -1e-12 * max(moments[-1], 0.0):
            return (f"the inertia tensor is not positive semi-definite (principal moments "
                    f"{', '.join(f'{m:.6g}' for m in moments)} kg m^2)")
        return None
    if moments[0] <= 0:
        return (f"the inertia tensor is not positive definite (principal moments "
                f"{', '.join(f'{m:.6g}' for m in moments)} kg m^2)")
    tol = 1e-12 * moments[-1]
    if consistency == "strict" and moments[0] + moments[1] < moments[2] - tol:
        return (f"the principal moments {', '.join(f'{m:.6g}' for m in moments)} kg m^2 "
                "break the triangle inequality (the largest exceeds the sum of the other "
                "two): no rigid body has them (consistency: lumped reads identified "
                "values that break it)")
    return None


def from_urdf(path: str | Path, *, text: str | None = None, armature=None, viscous=None,
              coulomb=None, coulomb_forward=None, coulomb_backward=None,
              locked=(), coulomb_velocity: float = 1e-3, consistency: str = "strict") -> Chain:
    """The serial chain of a URDF file (or of ``text``, named by ``path``).

    Parameters
    ----------
    path : str or Path
        The URDF file (read unless ``text`` is given).
    armature, viscous : array_like (n,), optional
        Reflected rotor inertia (kg m^2) and viscous friction (N m s/rad) per moving
        joint; viscous defaults to the URDF's ``dynamics damping``.
    coulomb : array_like (n,), optional
        A symmetric Coulomb level (N m); default the URDF's ``dynamics friction``.
    coulomb_forward, coulomb_backward : array_like (n,), optional
        Levels per direction (N m, positive), overriding ``coulomb``.
    locked : sequence of str, or mapping of str to float
        Joints held still (at 0, or at the given angle in rad or position in m), merged
        into their parent body like fixed joints.
    consistency : {"strict", "lumped"}
        What an inertia must satisfy (:func:`inertia_problem`).

    Raises
    ------
    UrdfError
        One line: the file, the element and its line, the problem.
    """
    source = str(path)
    if text is None:
        try:
            text = Path(path).read_text(encoding="utf-8")
        except (OSError, UnicodeDecodeError) as err:
            raise UrdfError(f"{source}: cannot be read ({err})") from None
    robot = parse(text, source)
    if consistency not in CONSISTENCY:
        raise UrdfError(f"{source}: consistency: {consistency!r} is not strict or lumped")
    reader = _Reader(source, consistency)
    locked = dict.fromkeys(locked, 0.0) if not isinstance(locked, dict) else dict(locked)

    links = {}
    for link in robot.findall("link"):
        name = link.attrib.get("name")
        if not name:
            raise reader.fail(link, "has no name")
        if name in links:
            raise reader.fail(link, "a second link of this name")
        links[name] = link
    joints = robot.findall("joint")
    child_of: dict[str, Element] = {}
    children: dict[str, list[Element]] = {}
    for j in joints:
        kind = j.attrib.get("type")
        if kind in REFUSED_KINDS:
            raise reader.fail(j, f"a {kind} joint; only serial arms of revolute, continuous, "
                              "prismatic and fixed joints are read")
        if kind not in KINDS:
            raise reader.fail(j, f"unknown joint type {kind!r}; one of "
                              f"{', '.join(KINDS)}")
        ends = {}
        for end in ("parent", "child"):
            e = j.find(end)
            if e is None or e.attrib.get("link") not in links:
                raise reader.fail(j, f"its {end} link is missing or not a <link> of the file")
            ends[end] = e.attrib["link"]
        if ends["child"] in child_of:
            raise reader.fail(j, f"link {ends['child']!r} is already the child of joint "
                              f"{child_of[ends['child']].attrib.get('name')!r} (line "
                              f"{child_of[ends['child']].line}): a closed loop")
        child_of[ends["child"]] = j
        siblings = children.setdefault(ends["parent"], [])
        if siblings:
            raise reader.fail(j, f"link {ends['parent']!r} already has child joint "
                              f"{siblings[0].attrib.get('name')!r} (line {siblings[0].line}):"
                              " a tree; only one chain from the root to a tip is read")
        siblings.append(j)
    roots = [name for name in links if name not in child_of]
    if len(roots) != 1:
        raise UrdfError(f"{source}: {len(roots)} root links ({', '.join(roots[:4])}); a "
                        "chain has one")
    unknown = set(locked) - {j.attrib.get("name") for j in joints}
    if unknown:
        raise UrdfError(f"{source}: locked: no joint named {', '.join(sorted(unknown))}")

    # walk root to tip, merging fixed (and locked) joints into the body before them
    moving: list[dict] = []
    pending_rot, pending_trans = np.eye(3), np.zeros(3)  # fixed transforms since the body
    body = reader.inertial(links[roots[0]])[0]           # the base's (it does not move)
    body_el: Element | None = links[roots[0]]
    link_name = roots[0]
    while link_name in children:
        j = children[link_name][0]
        child = j.find("child").attrib["link"]
        rot, trans = reader.origin(j)
        kind = KINDS[j.attrib["type"]]
        name = j.attrib.get("name", f"joint at line {j.line}")
        axis = np.array([1.0, 0.0, 0.0])
        if kind != "fixed":
            a_el = j.find("axis")
            axis = reader.numbers(a_el, "xyz", 3, "1 0 0") if a_el is not None else axis
            if np.linalg.norm(axis) < 1e-12:
                raise reader.fail(a_el, "the axis has zero length")
            axis = axis / np.linalg.norm(axis)
        inert, _ = reader.inertial(links[child])
        if kind == "fixed" or name in locked:
            # the child rigidly in the current body's frame (or the base's: it is static)
            if name in locked:
                at = float(locked[name])
                if kind == REVOLUTE:
                    rot = rot @ rotation_about(axis, np.asarray(at))
                else:
                    trans = trans + rot @ axis * at
            pending_rot, pending_trans = pending_rot @ rot, pending_rot @ trans + pending_trans
            placed = inert.moved(pending_rot, pending_trans)
            if moving:
                moving[-1]["body"] = moving[-1]["body"].plus(placed)
            link_name = child
            continue
        lower, upper = -np.inf, np.inf
        lim = j.find("limit")
        if j.attrib["type"] != "continuous" and lim is not None:
            lower, upper = reader.number(lim, "lower", 0.0), reader.number(lim, "upper", 0.0)
        dyn = j.find("dynamics")
        moving.append({
            "element": j, "name": name, "kind": kind,
            "rot": pending_rot @ rot, "trans": pending_rot @ trans + pending_trans,
            "axis": axis, "body": inert, "limits": (lower, upper), "link": links[child],
            "damping": reader.number(dyn, "damping", 0.0) if dyn is not None else 0.0,
            "friction": reader.number(dyn, "friction", 0.0) if dyn is not None else 0.0})
        pending_rot, pending_trans = np.eye(3), np.zeros(3)
        link_name = child
    del body, body_el
    if not moving:
        raise UrdfError(f"{source}: no moving joint on the chain from {roots[0]!r}")
    n = len(moving)
    arm = _per_joint(armature, n, "armature", source)
    massless_after = True
    for i in range(n - 1, -1, -1):  # M is singular if a joint moves nothing with inertia
        massless_after = massless_after and moving[i]["body"].is_empty
        if massless_after and arm[i] == 0:
            raise reader.fail(moving[i]["link"], f"no inertial, and nothing after joint "
                              f"{moving[i]['name']!r} has one: the joint moves no inertia")
    damping = np.array([m["damping"] for m in moving])
    level = np.array([m["friction"] for m in moving])
    sym = _per_joint(coulomb, n, "coulomb", source, level)
    friction = JointFriction(
        armature=arm, viscous=_per_joint(viscous, n, "viscous", source, damping),
        coulomb_forward=_per_joint(coulomb_forward, n, "coulomb_forward", source, sym),
        coulomb_backward=_per_joint(coulomb_backward, n, "coulomb_backward", source, sym))
    chain_joints = [Joint(m["name"], m["kind"], m["rot"], m["trans"], m["axis"], m["body"],
                          m["limits"]) for m in moving]
    return Chain(chain_joints, friction, coulomb_velocity,
                 name=robot.attrib.get("name", source), consistency=consistency)


def _per_joint(value, n: int, key: str, source: str, default=None) -> np.ndarray:
    """A per-joint list of length n, non-negative (or the default, else zeros)."""
    if value is None:
        return np.zeros(n) if default is None else np.asarray(default, dtype=float)
    arr = np.asarray(value, dtype=float)
    if arr.shape != (n,):
        raise UrdfError(f"{source}: {key}: {arr.size} values for {n} moving joints")
    if np.any(arr < 0) or not np.all(np.isfinite(arr)):
        raise UrdfError(f"{source}: {key}: every value must be finite and non-negative")
    return arr
