"""The serial-chain plant (any URDF or DH arm) against Pinocchio and Robotics Toolbox,
and the checks every correct rigid-body model passes."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from pumactl.plant import arm_path, from_dh, from_urdf
from pumactl.plant.dh import to_urdf

DATA = Path(__file__).parent / "data"
ARM7 = DATA / "arm7.urdf"
RTOL = 1e-10


def _arms():
    """(name, chain, URDF text Pinocchio reads): the 6-DOF PUMA and the UR5 through
    their URDF, and the made-up 7-joint arm, all frictionless (Pinocchio's dynamics
    have no friction)."""
    puma = from_dh(arm_path("puma560_6dof"))
    ur5 = from_dh(arm_path("ur5"))
    out = []
    for name, chain in (("puma560_6dof", puma), ("ur5", ur5)):
        text = to_urdf(chain)
        out.append((name, from_urdf(name, text=text, consistency="lumped", viscous=[0] * 6,
                                    coulomb=[0] * 6), text))
    text = ARM7.read_text()
    out.append(("arm7", from_urdf(ARM7, viscous=[0] * 7, coulomb=[0] * 7), text))
    return out


ARMS = _arms()


def _states(rng, chain, count=4):
    n = chain.n
    return [(rng.uniform(-1.5, 1.5, n), rng.uniform(-2, 2, n), rng.uniform(-3, 3, n))
            for _ in range(count)]


@pytest.mark.parametrize("name,chain,text", ARMS, ids=[a[0] for a in ARMS])
def test_crba_rnea_and_aba_equal_pinocchios(name, chain, text):
    pin = pytest.importorskip("pinocchio")
    model = pin.buildModelFromXML(text)
    data = model.createData()
    assert (model.nq, model.nv) == (chain.n, chain.n)
    rng = np.random.default_rng(20261224)
    for q, v, a in _states(rng, chain):
        M = pin.crba(model, data, q)
        M = np.triu(M) + np.triu(M, 1).T  # Pinocchio fills the upper triangle
        ours = chain.inertia(q)
        assert np.abs(ours - M).max() <= RTOL * np.abs(M).max()
        tau = pin.rnea(model, data, q, v, a)
        assert np.abs(chain.rnea(q[None], v[None], a[None])[0] - tau).max() \
            <= RTOL * np.abs(tau).max()
        qdd = pin.aba(model, data, q, v, tau)
        assert np.abs(chain.accel(q, v, tau) - qdd).max() <= RTOL * np.abs(qdd).max()
        assert np.allclose(chain.accel(q, v, tau), a, rtol=0, atol=1e-9 * np.abs(a).max())


def test_the_dh_table_and_its_urdf_are_the_same_chain():
    dh = from_dh(arm_path("puma560_6dof"))
    via = from_urdf("puma.urdf", text=to_urdf(dh), consistency="lumped",
                    armature=dh.friction.armature, viscous=dh.friction.viscous,
                    coulomb_forward=dh.friction.coulomb_forward,
                    coulomb_backward=dh.friction.coulomb_backward)
    rng = np.random.default_rng(5)
    q, v = rng.uniform(-2, 2, (8, 6)), rng.uniform(-2, 2, (8, 6))
    tau = rng.uniform(-20, 20, (8, 6))
    assert np.allclose(dh.accel(q, v, tau), via.accel(q, v, tau), rtol=1e-12, atol=1e-12)


def test_the_six_dof_puma_is_robotics_toolboxs_puma560():
    """M, the gravity load and rne with friction against RTB's DH.Puma560, to the 6
    significant figures the file rounds the joint-side armature and friction to."""
    rtb = pytest.importorskip("roboticstoolbox")
    robot = rtb.models.DH.Puma560()
    ours = from_dh(arm_path("puma560_6dof"))
    rng = np.random.default_rng(7)
    for q, v, a in _states(rng, ours):
        M = robot.inertia(q)
        assert np.abs(ours.inertia(q) - M).max() <= 5e-6 * np.abs(M).max()
        g = robot.gravload(q)
        assert np.abs(ours.gravity(q) - g).max() <= 1e-12 * np.abs(g).max()
        # RTB's rne adds the joint friction (its friction() is the opposing torque)
        tau = robot.rne(q, v, a)
        mine = ours.inertia(q) @ a + ours.coriolis(q, v) + ours.gravity(q) \
            + ours.friction_torque(v)
        assert np.abs(mine - tau).max() <= 5e-6 * np.abs(tau).max()


@pytest.mark.parametrize("name,chain,text", ARMS, ids=[a[0] for a in ARMS])
def test_m_is_symmetric_positive_definite_and_mdot_minus_2c_is_skew(name, chain, text):
    rng = np.random.default_rng(11)
    h = 1e-6
    for q, v, _a in _states(rng, chain):
        M = chain.inertia(q)
        assert np.array_equal(M, M.T) and np.linalg.eigvalsh(M)[0] > 0
        Mdot = (chain.inertia(q + h * v) - chain.inertia(q - h * v)) / (2 * h)
        S = Mdot - 2 * chain.coriolis_matrix(q, v)
        assert np.abs(S + S.T).max() <= 1e-6 * np.abs(Mdot).max()
        # and the Christoffel form reproduces the Coriolis vector
        assert np.allclose(chain.coriolis_matrix(q, v) @ v, chain.coriolis(q, v),
                           rtol=0, atol=1e-12 * max(1.0, np.abs(chain.coriolis(q, v)).max()))


@pytest.mark.parametrize("name,chain,text", ARMS, ids=[a[0] for a in ARMS])
def test_gravity_is_the_gradient_of_the_potential(name, chain, text):
    rng = np.random.default_rng(13)
    q = rng.uniform(-2, 2, chain.n)
    h = 1e-6
    grad = [(chain.potential(q + h * e) - chain.potential(q - h * e)) / (2 * h)
            for e in np.eye(chain.n)]
    assert np.allclose(chain.gravity(q), grad, rtol=0, atol=1e-6)


def _energy_drift(chain, q, v, dt: float, seconds: float) -> float:
    """The largest change of the total energy over an RK4 run with zero torque (J)."""
    zero = np.zeros_like(q)

    def f(q, v):
        return v, chain.accel(q, v, zero)

    e0 = chain.energy(q, v)[0]
    drift = 0.0
    for _ in range(round(seconds / dt)):
        k1 = f(q, v)
        k2 = f(q + dt / 2 * k1[0], v + dt / 2 * k1[1])
        k3 = f(q + dt / 2 * k2[0], v + dt / 2 * k2[1])
        k4 = f(q + dt * k3[0], v + dt * k3[1])
        q = q + dt / 6 * (k1[0] + 2 * k2[0] + 2 * k3[0] + k4[0])
        v = v + dt / 6 * (k1[1] + 2 * k2[1] + 2 * k3[1] + k4[1])
        drift = max(drift, abs(chain.energy(q, v)[0] - e0))
    return drift


@pytest.mark.slow  # 6 s an arm: 1,500 RK4 steps of the numpy chain
@pytest.mark.parametrize("name,chain,text", ARMS, ids=[a[0] for a in ARMS])
def test_energy_is_conserved_with_zero_torque_and_no_friction(name, chain, text):
    """RK4 for 0.5 s from a swinging start, no torque, no friction. The energy drifts
    by the integrator's error only: it falls as dt^4 (16x for half the step; at least
    10x is asked), and at 1 ms it stays under 1e-4 of the start's kinetic energy.
    Measured at 1 ms over 1 s: PUMA 2.5e-9 J of 0.16 J, UR5 2.3e-5 J of 0.32 J (its
    light wrist is the stiffest), arm7 1.4e-6 J of 0.64 J."""
    rng = np.random.default_rng(17)
    q, v = rng.uniform(-1, 1, (1, chain.n)), rng.uniform(-1, 1, (1, chain.n))
    kinetic = chain.energy(q, v)[0] - chain.potential(q)[0]
    coarse = _energy_drift(chain, q, v, 1e-3, 0.5)
    fine = _energy_drift(chain, q, v, 5e-4, 0.5)
    assert coarse <= 1e-4 * kinetic, (coarse, kinetic)
    assert fine <= coarse / 10 or coarse <= 1e-12 * kinetic, (coarse, fine)


def test_a_runs_bits_do_not_depend_on_its_batch():
    chain = from_dh(arm_path("puma560_6dof"))
    rng = np.random.default_rng(19)
    q, v, tau = (rng.uniform(-2, 2, (9, 6)) for _ in range(3))
    whole = chain.accel(q, v, tau)
    for i in (0, 4, 8):
        assert np.array_equal(chain.accel(q[i:i + 1], v[i:i + 1], tau[i:i + 1])[0], whole[i])
    assert chain.inertia(q.reshape(3, 3, 6)).shape == (3, 3, 6, 6)


def test_locked_joints_merge_into_the_body_before_them():
    """The PUMA with its wrist (joints 4 to 6) locked at 0 is a 3-joint chain whose
    dynamics are the 6-joint chain's with the wrist held: its first three rows."""
    full = from_dh(arm_path("puma560_6dof"))
    arm = from_dh(arm_path("puma560_6dof"), locked=("joint4", "joint5", "joint6"))
    assert arm.n == 3 and arm.joint_names == ["joint1", "joint2", "joint3"]
    rng = np.random.default_rng(23)
    q3, v3 = rng.uniform(-2, 2, 3), rng.uniform(-2, 2, 3)
    q6, v6 = np.r_[q3, 0, 0, 0], np.r_[v3, 0, 0, 0]
    assert np.allclose(arm.inertia(q3), full.inertia(q6)[:3, :3], rtol=0, atol=1e-12)
    assert np.allclose(arm.gravity(q3), full.gravity(q6)[:3], rtol=0, atol=1e-12)
    assert np.allclose(arm.coriolis(q3, v3), full.coriolis(q6, v6)[:3], rtol=0, atol=1e-12)
    urdf = from_urdf(ARM7, locked={"j4": 0.05})
    assert urdf.n == 6 and "j4" not in urdf.joint_names


def test_the_asymmetric_coulomb_levels_oppose_the_motion():
    puma = from_dh(arm_path("puma560_6dof"))
    f = puma.friction
    assert f.coulomb_forward[0] != f.coulomb_backward[0]  # RTB's Puma560 has both
    ahead, back = puma.friction_torque(np.full(6, 1.0)), puma.friction_torque(np.full(6, -1.0))
    assert np.allclose(ahead, f.viscous + f.coulomb_forward)
    assert np.allclose(back, -(f.viscous + f.coulomb_backward))


@pytest.mark.parametrize("name,chain,text", ARMS, ids=[a[0] for a in ARMS])
def test_the_compiled_chain_is_the_numpy_chain(name, chain, text):
    """The arm's generated code (pumactl.plant.chain_loop, what the loop integrates)
    against the numpy chain, on the same states: within 1e-12 relative; and a member's bits do not
    depend on its batch."""
    from pumactl.plant import chain_loop

    if not chain_loop.available():
        pytest.skip("numba is not installed")
    fast = chain_loop.CompiledChain(chain)
    rng = np.random.default_rng(29)
    q, v, tau, qd_r, qdd_r = (rng.uniform(-2, 2, (6, chain.n)) for _ in range(5))
    for ours, ref in ((fast.accel2(q, v, tau), chain.accel2(q, v, tau)),
                      (fast.model_torque(q, v, qd_r, qdd_r),
                       chain.model_torque(q, v, qd_r, qdd_r)),
                      (fast.gravity2(q), chain.gravity2(q))):
        assert np.abs(ours - ref).max() <= 1e-12 * np.abs(ref).max()
    assert np.array_equal(fast.accel2(q[2:3], v[2:3], tau[2:3])[0], fast.accel2(q, v, tau)[2])
    step = fast.rk4_stepper(1e-3, 2)
    assert np.array_equal(step(0, q[4:5], v[4:5], tau[4:5])[0][0], step(0, q, v, tau)[0][4])


@pytest.mark.parametrize("name,chain,text", ARMS, ids=[a[0] for a in ARMS])
def test_a_members_bits_do_not_depend_on_its_lane_block_or_batch(name, chain, text):
    """The generated code runs members in blocks of LANES lanes: a member alone, at
    another lane, in a short last block, or on one thread gives the same bits, for the
    RK4 period, the accelerations and the model term; drawn arms (one per member) too."""
    from pumactl.plant import chain_loop, chain_module

    if not chain_loop.available():
        pytest.skip("numba is not installed")
    N = chain_module.LANES + 7  # a whole block and a short one
    rng = np.random.default_rng(37)
    q, v, tau, qd_r, qdd_r = (rng.uniform(-2, 2, (N, chain.n)) for _ in range(5))
    fast = chain_loop.CompiledChain(chain)
    alone = chain_loop.CompiledChain(chain, threads=1)
    step, step1 = fast.rk4_stepper(1e-3, 2), alone.rk4_stepper(1e-3, 2)
    whole = step(0, q, v, tau)
    for m in (0, 5, N - 1):
        one = slice(m, m + 1)
        assert np.array_equal(step1(0, q[one], v[one], tau[one])[0][0], whole[0][m])
        assert np.array_equal(step1(0, q[one], v[one], tau[one])[1][0], whole[1][m])
        assert np.array_equal(alone.accel2(q[one], v[one], tau[one])[0],
                              fast.accel2(q, v, tau)[m])
        assert np.array_equal(alone.model_torque(q[one], v[one], qd_r[one], qdd_r[one])[0],
                              fast.model_torque(q, v, qd_r, qdd_r)[m])
    shifted = np.roll(np.arange(N), 3)  # every member at another lane
    again = step(0, q[shifted], v[shifted], tau[shifted])
    assert np.array_equal(again[0], whole[0][shifted])
    drawn = chain_loop.CompiledChain([chain] * N)  # one arm per member, the same arm
    assert np.array_equal(drawn.rk4_stepper(1e-3, 2)(0, q, v, tau)[0], whole[0])


def test_the_generated_code_folds_the_geometry():
    """What the arm's geometry fixes is folded into the text: the 6-DOF PUMA's
    articulated-body algorithm is about 2,100 operations (2,133 when written); an axis off
    the coordinate axes takes Rodrigues' formula."""
    from pumactl.plant import chain_codegen

    geo = chain_codegen.geometry(from_dh(arm_path("puma560_6dof")))
    counts = chain_codegen.operation_counts(geo)
    assert 1500 < counts["aba"] < 2600, counts
    assert counts["model"] < 2600 and counts["gravity"] < 400, counts
    arm7 = chain_codegen.geometry(from_urdf(ARM7))
    assert any(not all(abs(x) in (0.0, 1.0) for x in g[3]) for g in arm7)  # an axis off z
    assert chain_codegen.operation_counts(arm7)["aba"] > 0


def test_the_akb_closed_form_is_a_chain_to_the_precision_of_its_constants():
    """The AKB constants are lumped (25 sums of link parameters) and printed to 2 or 3
    significant figures, so no link table reproduces them exactly. The chain of the
    PUMA's geometry (the 6-DOF file's, wrist locked; AKB's joint directions are all
    reversed from it) is linear in its link parameters: the least-squares link data
    for the AKB inverse dynamics at 200 random states must reproduce the closed form
    at 200 other states as closely as the constants' own rounding allows (the spread of
    the torque when each constant moves within half its last printed digit).
    Measured: 8.9e-5 relative (RMS; 1.9e-3 N m), the rounding's 8.1e-4 (4.2e-4 to
    1.1e-3 over 20 draws)."""
    from pumactl.plant import chain_codegen, chain_loop
    from pumactl.plant.params import NOMINAL, USED_BY_ARM, Puma560Params, index_of
    from pumactl.plant.puma560 import Puma560

    if not chain_loop.available():
        pytest.skip("numba is not installed")
    arm = from_dh(arm_path("puma560_6dof"), locked=("joint4", "joint5", "joint6"))
    code = chain_loop.generated(chain_codegen.geometry(arm))
    rows = chain_codegen.PER_JOINT * 3
    rng = np.random.default_rng(41)

    def states(count):
        return (rng.uniform(-np.pi, np.pi, (count, 3)), rng.uniform(-2, 2, (count, 3)),
                rng.uniform(-5, 5, (count, 3)))

    def akb(plant, q, qd, qdd):
        return (np.einsum("nij,nj->ni", plant.inertia(q), qdd) + plant.coriolis(q, qd)
                + plant.gravity(q))

    def regressor(q, qd, qdd):  # the chain's torque is linear in its link inputs
        columns = []
        for p in range(rows):
            unit = np.zeros((1, rows))
            unit[0, p] = 1.0
            out = np.empty_like(q)
            code.model_chunk(-q, -qd, -qd, -qdd, unit, 0, out)
            columns.append(-out.ravel())
        return np.stack(columns, axis=1)

    fit_states, check_states = states(200), states(200)
    nominal = Puma560()
    link_data = np.linalg.lstsq(regressor(*fit_states), akb(nominal, *fit_states).ravel(),
                                rcond=None)[0]
    truth = akb(nominal, *check_states).ravel()
    residual = np.sqrt(np.mean((regressor(*check_states) @ link_data - truth) ** 2))
    spread = []
    for _ in range(20):  # each used constant within half its last printed digit
        values = NOMINAL.copy()
        for name in USED_BY_ARM:
            i = index_of(name)
            digits = len(repr(abs(float(values[i]))).split(".")[1])
            values[i] += rng.uniform(-0.5, 0.5) * 10.0 ** -digits
        moved = akb(Puma560(Puma560Params(values)), *check_states).ravel()
        spread.append(np.sqrt(np.mean((moved - truth) ** 2)))
    scale = np.sqrt(np.mean(truth ** 2))
    assert residual <= np.median(spread), (residual / scale, np.median(spread) / scale)
