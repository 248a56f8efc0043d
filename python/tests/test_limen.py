"""The Python package against independent methods: pinocchio's forward kinematics on the
youBot's URDF, the limen binary's own output for the same inputs (sampling, files,
simulation), and bad input that must raise the right exception, never crash.

LIMEN_BIN names the limen binary (CI: the one `cargo test` built); the repository root
is two folders up.
"""

import subprocess
import sys
import threading
import time

import numpy as np
import pinocchio as pin
import pytest
import tomllib

import limen

from binary import ROOT, assert_columns_match, run, write_path_csv


@pytest.fixture(scope="module")
def youbot():
    return limen.Arm.youbot()


@pytest.fixture(scope="module")
def cloud(youbot):
    return youbot.sample(0.005)


def within_limits(arm, n, seed=1):
    """n configurations of the positioning joints, from a grid inside the sampled angles."""
    rng = np.random.default_rng(seed)
    c = arm.sample(0.02)
    lo, hi = c.angles[:, :3].min(axis=0), c.angles[:, :3].max(axis=0)
    return lo + rng.random((n, 3)) * (hi - lo)


def test_forward_kinematics_matches_pinocchio_on_the_youbot_urdf(youbot):
    urdf = ROOT / "arms" / "urdf" / "youbot_arm.urdf"
    spec = tomllib.loads((ROOT / "arms" / "youbot.toml").read_text())
    model = pin.buildModelFromUrdf(str(urdf))
    data = model.createData()
    tip = model.getFrameId(spec["tip"])
    point = np.array(spec.get("point_m", [0.0, 0.0, 0.0]))
    q3 = within_limits(youbot, 200)
    ours = youbot.forward(q3)
    full = youbot.joint_values(q3)
    names = youbot.chain_joints
    worst = 0.0
    for k in range(len(q3)):
        q = pin.neutral(model)
        for name, value in zip(names, full[k]):
            j = model.getJointId(name)
            q[model.joints[j].idx_q] = value
        pin.framesForwardKinematics(model, data, q)
        placement = data.oMf[tip]
        expected = placement.rotation @ point + placement.translation
        worst = max(worst, np.abs(expected - ours[k]).max())
    assert worst < 1e-9, worst


def test_inverse_kinematics_round_trips(youbot):
    q = within_limits(youbot, 100, seed=2)
    p = youbot.forward(q)
    q_back, ok = youbot.inverse(p)
    assert np.abs(youbot.forward(q_back) - p).max() < 1e-9
    assert ok.dtype == np.bool_ and ok.shape == (100,)


def test_sampling_matches_the_binary(youbot, tmp_path):
    ply = tmp_path / "youbot.ply"
    run("sample", "--spacing", "5mm", "--out", ply)
    theirs = limen.read_cloud(ply)
    ours = youbot.sample(0.005)
    assert len(ours) == len(theirs["positions"])
    assert np.array_equal(ours.labels, theirs["labels"])
    assert np.abs(ours.positions - theirs["positions"]).max() < 1e-12
    assert ours.labels_table[0] == "A1min"


def test_local_retrieval_holds_every_sample_near_the_clamped_point(youbot, cloud):
    """Brute force, as the paper defines the windows: for commands 0.05 rad beyond A2's
    limit (from samples of that surface), every window's surface has each of its samples
    within the contact radius of the window's clamped point among those fetched, and far
    fewer than the whole cloud are fetched."""
    code = next(c for c, _, label in youbot.surfaces if label == "A2max")
    on = np.flatnonzero(cloud.labels == code)
    q_all = cloud.angles[:, 1]
    bound = cloud.angles[on[0], 1]
    outward = -1.0 if abs(bound - q_all.min()) < abs(bound - q_all.max()) else 1.0
    rng = np.random.default_rng(3)
    for i in rng.choice(on, 30, replace=False):
        q = cloud.angles[i, :3].copy()
        q[1] += 0.05 * outward
        command = youbot.forward(q[None, :])[0]
        local = cloud.local(youbot, command, 0.01)
        fetched = set(local["indices"].tolist())
        assert local["windows"], "a command beyond a limit reaches it"
        assert code in [s for s, _ in local["windows"]]
        for surface, clamped in local["windows"]:
            mine = np.flatnonzero(cloud.labels == surface)
            near = mine[np.linalg.norm(cloud.positions[mine] - clamped, axis=1) <= 0.01]
            assert set(near.tolist()) <= fetched
        assert 0 < len(fetched) < len(cloud) / 2


def test_local_retrieval_refuses_another_arms_cloud(cloud):
    so101 = limen.Arm.from_file(ROOT / "arms" / "so101.toml")
    with pytest.raises(limen.ParameterError, match="not sampled from"):
        cloud.local(so101, [0.2, 0.0, 0.1], 0.01)


@pytest.mark.parametrize("name", ["cloud.ply", "cloud.pcd", "cloud.csv"])
def test_files_round_trip(cloud, tmp_path, name):
    path = tmp_path / name
    cloud.write(path)
    back = limen.read_cloud(path)
    tolerance = 1e-6 if name.endswith(".pcd") else 1e-9  # PCD stores float positions
    assert np.abs(back["positions"] - cloud.positions).max() < tolerance
    assert np.array_equal(back["labels"], cloud.labels)


def test_simulate_matches_the_binary(youbot, cloud, tmp_path):
    t = np.arange(3000) * 1e-3
    path = np.stack([0.01 * np.sin(t), 0.0 * t, -0.08 * t / t[-1]], axis=1)
    write_path_csv(tmp_path / "hip.csv", path)
    run("simulate", "--input", tmp_path / "hip.csv", "--output", tmp_path / "ticks.csv", "--renderer", "exact")
    ours = limen.simulate(youbot, path, renderer="exact")
    assert_columns_match(ours, tmp_path / "ticks.csv")
    assert "contact" in ours["state"]


def test_a_tick_loop_of_ten_thousand_ticks(youbot, cloud):
    t = limen.Teleoperator(youbot, cloud)
    assert type(t).__name__ == "Teleoperator" and type(t).__module__ == "limen"
    hips = np.zeros((10_000, 3))
    hips[:, 2] = -np.linspace(0.0, 0.08, 10_000)
    started = time.perf_counter()
    forces = [t.tick(h)["force_in_device_n"] for h in hips]
    python_rate = len(hips) / (time.perf_counter() - started)
    native_rate = limen.native_tick_rate(youbot, hips, cloud)
    print(f"\n10,000 ticks: {python_rate:,.0f} ticks/s from Python, {native_rate:,.0f} in Rust")
    assert len(forces) == 10_000
    magnitudes = np.linalg.norm(forces, axis=1)
    assert magnitudes.max() <= 3.3 + 1e-9
    assert magnitudes[-1] > 1.0, "the stylus pushed 8 cm into a limit"


def exact_session(arm):
    path = np.zeros((60_000, 3))
    path[:, 2] = -0.08 * np.sin(np.linspace(0.0, 20.0, 60_000)) ** 2
    limen.simulate(arm, path, renderer="exact")


@pytest.mark.parametrize(
    "work",
    [lambda a: a.sample(0.002), exact_session],
    ids=["sampling", "simulation"],
)
def test_sampling_and_simulation_release_the_gil(youbot, work):
    counted = []
    done = threading.Event()

    def count():
        while not done.is_set():
            counted.append(1)
            time.sleep(0.0005)

    t = threading.Thread(target=count)
    t.start()
    started = time.perf_counter()
    work(youbot)
    took = time.perf_counter() - started
    done.set()
    t.join()
    # The other thread ran while the Rust side worked (a held GIL would leave it at
    # about one count): at least a tenth of what its sleeps allow.
    assert len(counted) >= max(3, int(0.1 * took / 0.0005)), (len(counted), took)


@pytest.mark.parametrize(
    "call, error, words",
    [
        (lambda a: a.forward(np.zeros((4, 2))), limen.InputError, "N x 3"),
        (lambda a: a.forward(np.array([[np.nan, 0.0, 0.0]])), limen.InputError, "finite"),
        (lambda a: a.inverse(np.array([[np.inf, 0.0, 0.0]])), limen.InputError, "finite"),
        (lambda a: a.sample(-1.0), limen.ParameterError, "spacing"),
        (lambda a: a.sample(float("nan")), limen.ParameterError, "spacing"),
        (lambda a: limen.Teleoperator(a, renderer="cloud"), limen.ParameterError, "needs a cloud"),
        (lambda a: a.forward(np.zeros(3)), limen.InputError, "shape"),
        (lambda a: a.forward([["a", "b", "c"]]), limen.InputError, "numbers"),
        (lambda a: a.joint_values(np.array([[np.nan, 1.0, -1.0]])), limen.InputError, "finite"),
        (lambda a: limen.Teleoperator(a).tick([0.0, 0.0]), limen.InputError, "3 numbers"),
        (lambda a: limen.Teleoperator(a).line_up([1e308, 1e308, 0.0]), limen.InputError, "finite"),
        (lambda a: limen.Teleoperator(a, renderer="magic"), limen.ParameterError, "renderer"),
        (lambda a: limen.Teleoperator(a, renderer="exact", device="joystick"), limen.ParameterError, "device"),
        (lambda a: limen.Arm.from_file("/no/such/arm.toml"), limen.FileError, "arm.toml"),
        (lambda a: limen.read_cloud("/no/such/cloud.ply"), limen.FileError, "cloud.ply"),
    ],
)
def test_bad_input_raises_the_right_error(youbot, call, error, words):
    with pytest.raises(error) as raised:
        call(youbot)
    assert words in str(raised.value)
    assert issubclass(error, limen.Error)


def test_bad_files_raise_and_do_not_crash(tmp_path):
    arm_file = tmp_path / "arm.toml"
    arm_file.write_text('name = "x"\nurdf = "nowhere.urdf"\n')
    with pytest.raises(limen.Error) as raised:
        limen.Arm.from_file(arm_file)
    assert "arm.toml" in str(raised.value)
    # A file whose fields describe no arm is an ArmError naming the field; one that
    # cannot be read at all a FileError.
    typo = tmp_path / "typo.toml"
    text = (ROOT / "arms" / "panda.toml").read_text().replace("positioning", "positionning")
    typo.write_text(text.replace('urdf = "urdf/', f'urdf = "{ROOT / "arms" / "urdf"}/'))
    with pytest.raises(limen.ArmError, match="position"):
        limen.load_arm(typo)
    with pytest.raises(limen.FileError):
        limen.Arm.from_file(tmp_path / "missing.toml")
    garbage = tmp_path / "cloud.ply"
    garbage.write_bytes(b"ply\nformat binary_little_endian 1.0\nelement vertex 99\nend_header\n\x00\x01")
    with pytest.raises(limen.FileError):
        limen.read_cloud(garbage)
    # The interpreter is still here after all of the above.
    assert sys.version_info >= (3, 9)


def test_the_readme_example_runs(tmp_path):
    script = ROOT / "python" / "examples" / "quickstart.py"
    out = subprocess.run([sys.executable, str(script), str(tmp_path)], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "contact from t =" in out.stdout
    for name in ["surface.png", "force.png"]:
        assert (tmp_path / name).stat().st_size > 10_000, name


def test_the_clouds_arrays_share_its_memory(youbot, tmp_path):
    c = youbot.sample(0.01)
    positions, angles, labels = c.positions, c.angles, c.labels
    # One memory, however often asked: no copy.
    assert np.shares_memory(positions, c.positions)
    assert np.shares_memory(angles, c.angles)
    assert np.shares_memory(labels, c.labels)
    assert positions.shape == (len(c), 3) and angles.shape == (len(c), 4)
    assert labels.shape == (len(c),) and labels.dtype == np.uint8
    for a in (positions, angles, labels):
        assert not a.flags.writeable
        with pytest.raises(ValueError):
            a[0] = 0
    # The values are the cloud's: the binary PLY it writes holds the same numbers.
    c.write(tmp_path / "c.ply")
    back = limen.read_cloud(tmp_path / "c.ply")
    assert np.array_equal(back["positions"], positions)
    assert back["joint_columns"] == c.joint_columns
    assert np.array_equal(back["joint_values"], c.joint_values)
    names = c.joint_columns
    for k in range(3):
        q = back["joint_values"][:, names.index("q_" + youbot.positioning_joints[k])]
        assert np.array_equal(q, angles[:, k])
    assert np.array_equal(back["labels"], labels)
    # The arrays keep the cloud's memory alive after the cloud is gone.
    copy = positions.copy()
    del c
    import gc

    gc.collect()
    assert np.array_equal(positions, copy)


def test_the_type_stubs_match_the_module(tmp_path):
    # mypy's stubtest imports the installed module and compares every name, signature and
    # default with __init__.pyi (PEP 800 disjoint bases aside: typing has no marker for
    # them on Python 3.9).
    result = subprocess.run(
        [sys.executable, "-m", "mypy.stubtest", "--ignore-disjoint-bases", "limen"],
        cwd=tmp_path,
        capture_output=True,
        text=True,
    )
    assert result.returncode == 0, result.stdout + result.stderr


def test_arrays_lists_and_any_memory_order_are_taken(youbot):
    q = np.array([[0.5, 0.3, -0.6], [1.0, 0.2, -0.4]])
    expected = youbot.forward(q)
    assert np.array_equal(youbot.forward(q.tolist()), expected)
    assert np.array_equal(youbot.forward(np.asfortranarray(q)), expected)
    wide = np.zeros((2, 6))
    wide[:, ::2] = q
    assert np.array_equal(youbot.forward(wide[:, ::2]), expected)
    assert np.array_equal(youbot.forward(np.array([[0, 0, 0]])), youbot.forward(np.zeros((1, 3))))


def test_both_teleoperators_name_the_driver_command_alike(youbot, cloud):
    # The controller's joints are `command_driver_rad` from either kind of arm (0.1 called
    # them `command_joints_rad` for three joints, kept as an alias).
    out = limen.Teleoperator(youbot, cloud).tick([0.0, 0.0, 0.0])
    assert np.array_equal(out["command_driver_rad"], out["command_joints_rad"])
    assert len(out["command_driver_rad"]) == 5  # arm_joint_1..5
    whole = limen.WholeArm.from_file(str(ROOT / "arms" / "panda-7dof.toml"))
    out = limen.WholeTeleoperator(whole).tick([0.0, 0.0, 0.0])
    assert len(out["command_driver_rad"]) == 7


def test_line_up_puts_the_robot_under_the_stylus(youbot, cloud):
    # From home the stylus is far from the proxy: the start-up gate keeps the force off
    # until they meet. Lined up first, the force is on from the first tick.
    hips = np.zeros((1500, 3))
    hips[:, 2] = -np.linspace(0.0, 0.08, 1500)
    at_home = limen.Teleoperator(youbot, cloud)
    lined = limen.Teleoperator(youbot, cloud)
    lined.line_up(hips[0])
    home_ticks = [at_home.tick(h) for h in hips]
    lined_ticks = [lined.tick(h) for h in hips]
    assert lined_ticks[300]["force_scale"] == 1.0  # settled, then ramped in over 0.25 s
    assert np.linalg.norm(lined_ticks[-1]["force_in_device_n"]) > 1.0
    assert max(t["force_scale"] for t in home_ticks) == 0.0
    assert lined_ticks[-1]["input_valid"] and home_ticks[-1]["input_valid"]
    # The same path through simulate (which lines up the same way) gives the same forces.
    logged = limen.simulate(youbot, hips, cloud)
    assert np.allclose(logged["force_z"], [t["force_in_device_n"][2] for t in lined_ticks], atol=1e-6)
