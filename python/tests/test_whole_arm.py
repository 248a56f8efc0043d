"""Arms positioned by all their joints from Python: the kinematics against pinocchio, the
tick against the `limen` binary, the limits on every tick, and bad input.

LIMEN_BIN names the limen binary, as in test_limen.py.
"""

import time

import numpy as np
import pinocchio as pin
import pytest

import limen

from binary import ROOT, assert_columns_match, run, write_path_csv

ARMS = {
    "panda": (ROOT / "arms" / "panda-7dof.toml", ROOT / "arms" / "urdf" / "panda.urdf", "panda_hand_tcp"),
    "ur5": (ROOT / "arms" / "ur5-6dof.toml", ROOT / "arms" / "urdf" / "ur5_robot.urdf", "tool0"),
}


@pytest.fixture(scope="module", params=sorted(ARMS))
def arm_and_model(request):
    arm_file, urdf, tip = ARMS[request.param]
    model = pin.buildModelFromUrdf(str(urdf))
    return limen.WholeArm.from_file(arm_file), model, model.getFrameId(tip)


def configurations(arm, n, seed=3):
    """`n` joint arrays within every joint's range (held joints at home)."""
    rng = np.random.default_rng(seed)
    lo = np.where(np.isfinite(arm.lower_rad), arm.lower_rad, -np.pi)
    hi = np.where(np.isfinite(arm.upper_rad), arm.upper_rad, np.pi)
    q = rng.uniform(lo, hi, size=(n, arm.dof))
    q[:, arm.held] = arm.home_rad[arm.held]
    return q


def pin_configuration(arm, model, q):
    """pinocchio's configuration for limen's joint values (other joints at neutral)."""
    out = pin.neutral(model)
    for name, value in zip(arm.joints, q):
        out[model.joints[model.getJointId(name)].idx_q] = value
    return out


def test_tool_pose_matches_pinocchio(arm_and_model):
    arm, model, frame = arm_and_model
    data = model.createData()
    q = configurations(arm, 200)
    poses = arm.tool_pose(q)
    points = arm.forward(q)
    assert poses.shape == (200, 4, 4) and points.shape == (200, 3)
    for row, pose, point in zip(q, poses, points):
        pin.framesForwardKinematics(model, data, pin_configuration(arm, model, row))
        placement = data.oMf[frame]
        expected = placement.act(arm.point_in_tip)
        assert np.allclose(point, expected, atol=1e-9)
        assert np.allclose(pose[:3, 3], expected, atol=1e-9)
        assert np.allclose(pose[:3, :3], placement.rotation, atol=1e-9)
        assert np.allclose(pose[3], [0, 0, 0, 1])


def test_every_demo_command_keeps_the_tool_orientation(arm_and_model, tmp_path):
    """`limen demo` on the arm file: on every tick of every session's log, the tool of the
    commanded configuration (the `q_<joint>` columns), by pinocchio on the URDF, stays
    within the held orientation's tolerance of the tool at home. (The command limiter once
    moved each joint toward the proxy at its own rate: the Panda's commanded tool turned
    31 degrees with a tolerance of 1.)"""
    arm, model, frame = arm_and_model
    data = model.createData()
    kind, tolerance = arm.orientation
    assert kind == "held"
    file = next(f for f, _, _ in ARMS.values() if limen.WholeArm.from_file(f).name == arm.name)
    run("demo", "--arm", file, "--out", tmp_path)

    def rotation(q):
        pin.framesForwardKinematics(model, data, pin_configuration(arm, model, q))
        return data.oMf[frame].rotation.copy()

    held = rotation(arm.home_rad)
    logs = sorted(tmp_path.glob("ticks-*.csv"))
    assert len(logs) >= 9
    columns = ["q_" + name for name in arm.joints]
    worst, ticks = 0.0, 0
    for log in logs:
        header = log.read_text().split("\n", 1)[0].split(",")
        index = [header.index(c) for c in columns]
        q = np.loadtxt(log, delimiter=",", skiprows=1, usecols=index, ndmin=2)
        for row in q:
            worst = max(worst, np.linalg.norm(pin.log3(held.T @ rotation(row))))
        ticks += len(q)
    assert ticks > 50_000
    assert worst <= tolerance + 1e-6, f"the commanded tool {np.degrees(worst):.3f} degrees off"
    assert worst > 0.5 * tolerance, "the sessions never tried the tolerance"


def test_jacobian_matches_pinocchio(arm_and_model):
    arm, model, frame = arm_and_model
    data = model.createData()
    for row in configurations(arm, 50, seed=4):
        j = arm.jacobian(row)
        assert j.shape == (6, arm.dof)
        qp = pin_configuration(arm, model, row)
        theirs = pin.computeFrameJacobian(model, data, qp, frame, pin.LOCAL_WORLD_ALIGNED)
        columns = [model.joints[model.getJointId(n)].idx_v for n in arm.joints]
        assert np.allclose(j, theirs[:, columns], atol=1e-9)


def test_limits_and_home(arm_and_model):
    arm, model, _ = arm_and_model
    for name, lo, hi in zip(arm.joints, arm.lower_rad, arm.upper_rad):
        jid = model.getJointId(name)
        idx = model.joints[jid].idx_q
        # The arm file may narrow a range (the UR5's shoulder lift), never widen it.
        assert lo >= model.lowerPositionLimit[idx] - 1e-12
        assert hi <= model.upperPositionLimit[idx] + 1e-12
        assert arm.velocity_rad_s[arm.joints.index(name)] > 0
    assert arm.within_limits(arm.home_rad[None, :]).tolist() == [True]
    outside = arm.home_rad.copy()
    outside[1] = arm.upper_rad[1] + 0.1
    assert arm.within_limits(outside[None, :]).tolist() == [False]
    assert arm.orientation[0] == "held" and arm.orientation[1] == pytest.approx(np.radians(1.0))


def stylus_path(n=5000):
    """Away from home and out past the reach along the device's z (towards the
    operator), then back: slowly enough (at most 0.08 m/s at the device) for the
    Panda's joints to follow within their acceleration limits, so that the force gate
    opens before the push."""
    s = np.linspace(0.0, 1.0, n)
    push = 0.12 * np.sin(np.pi * s)
    return np.stack([0.01 * np.sin(6 * s), 0.0 * s, push], axis=1)


def test_simulate_matches_the_binary(tmp_path):
    arm_file = ARMS["panda"][0]
    arm = limen.WholeArm.from_file(arm_file)
    path = stylus_path()
    write_path_csv(tmp_path / "hip.csv", path)
    run("simulate", "--arm", arm_file, "--input", tmp_path / "hip.csv", "--output", tmp_path / "ticks.csv")
    ours = limen.simulate(arm, path)
    assert_columns_match(ours, tmp_path / "ticks.csv")
    assert "contact" in ours["state"]


def test_the_tick_keeps_every_limit_and_matches_simulate():
    arm = limen.WholeArm.from_file(ARMS["panda"][0])
    path = stylus_path()
    teleop = limen.WholeTeleoperator(arm)
    ticks = [teleop.tick(h) for h in path]
    commands = np.array([t["command_rad"] for t in ticks])
    assert commands.shape == (len(path), arm.dof)
    assert arm.within_limits(commands).all()
    rates = np.array([t["command_velocity_rad_s"] for t in ticks])
    assert (np.abs(rates) <= arm.velocity_rad_s * (1 + 1e-9)).all()
    errors = np.array([t["orientation_error_rad"] for t in ticks])
    assert errors.max() <= np.radians(1.0) + 1e-9
    forces = np.linalg.norm([t["force_in_device_n"] for t in ticks], axis=1)
    assert forces.max() > 0.5, "the stylus pushed past the reach"
    # The dict of a tick and simulate's columns say the same.
    logged = limen.simulate(arm, path)
    for k, name in enumerate(arm.joints):
        column = logged["q_" + name]
        assert np.allclose(commands[:, k], column, rtol=0, atol=1e-12)
    assert [t["state"] for t in ticks] == logged["state"]
    # `active` says what the log's column says (joint limits, speed, reach...).
    assert ["+".join(t["active"]) or "-" for t in ticks] == logged["active"]
    assert "reach" in logged["active"] or any("panda_joint" in a for a in logged["active"])
    # The command follows the arm's kinematics: the proxy's point is FK of its joints.
    proxies = np.array([t["proxy_rad"] for t in ticks])
    points = np.array([t["proxy_in_robot"] for t in ticks])
    assert np.allclose(arm.forward(proxies), points, atol=1e-9)


def test_load_arm_takes_either_kind():
    assert isinstance(limen.load_arm(ROOT / "arms" / "panda-7dof.toml"), limen.WholeArm)
    assert isinstance(limen.load_arm(ROOT / "arms" / "panda.toml"), limen.Arm)
    with pytest.raises(limen.ArmError, match="WholeArm.from_file"):
        limen.Arm.from_file(ROOT / "arms" / "panda-7dof.toml")
    with pytest.raises(limen.ArmError, match="Arm.from_file"):
        limen.WholeArm.from_file(ROOT / "arms" / "panda.toml")
    with pytest.raises(limen.FileError):
        limen.load_arm(ROOT / "arms" / "no-such-arm.toml")


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda a: a.forward(np.zeros((2, 3))), limen.InputError, "N x 7"),
        (lambda a: a.tool_pose(np.full((1, 7), np.nan)), limen.InputError, "not finite"),
        (lambda a: a.jacobian(np.zeros(3)), limen.InputError, "7 values"),
        (lambda a: a.within_limits(np.zeros((4, 6))), limen.InputError, "panda_joint1"),
        (lambda a: limen.WholeTeleoperator(a, device="falcon"), limen.ParameterError, "omni"),
        (lambda a: limen.simulate(a, np.zeros((3, 3)), renderer="exact"), limen.ParameterError, "renderer"),
        (lambda a: limen.simulate(a, np.zeros((3, 2))), limen.InputError, "N x 3"),
    ],
)
def test_bad_input_raises_the_right_error(call, error, words):
    arm = limen.WholeArm.from_file(ARMS["panda"][0])
    with pytest.raises(error, match=words):
        call(arm)


def test_bad_stylus_positions_hold_the_robot():
    arm = limen.WholeArm.from_file(ARMS["panda"][0])
    teleop = limen.WholeTeleoperator(arm)
    for h in [[0.0, 0.0, 0.0]] * 10 + [[np.nan, 0.0, 0.0], [0.0, 1.8e308, 0.0], [np.inf] * 3]:
        out = teleop.tick(h)
        assert np.isfinite(out["command_rad"]).all()
        assert arm.within_limits(out["command_rad"][None, :]).all()
    assert np.linalg.norm(out["force_in_device_n"]) == 0.0


def test_a_whole_arm_tick_loop_of_ten_thousand_ticks():
    arm = limen.WholeArm.from_file(ARMS["panda"][0])
    teleop = limen.WholeTeleoperator(arm)
    hips = np.zeros((10_000, 3))
    hips[:, 2] = np.linspace(0.0, 0.12, 10_000)
    started = time.perf_counter()
    ticks = [teleop.tick(h) for h in hips]
    python_rate = len(hips) / (time.perf_counter() - started)
    native_rate = limen.native_tick_rate(arm, hips)
    print(f"\n10,000 Panda ticks: {python_rate:,.0f} ticks/s from Python, {native_rate:,.0f} in Rust")
    assert len(ticks) == 10_000
    assert arm.within_limits(np.array([t["command_rad"] for t in ticks])).all()
