"""hippojax.log: schemas, ROS 2 decoding, exact round trip, fixed-point JSON numbers, live reads."""

from __future__ import annotations

import json
import time

import jsonschema
import numpy as np
import pytest
from mcap.reader import make_reader

from hippojax.log import Body, McapLogWriter, RunRecord, Sphere, read_run, read_topics, write_run
from hippojax.log._encode import format_fixed, quat_wxyz_from_euler

# positions are written to 1e-6 m and quaternions to 1e-9 in the JSON topics; half a unit of rounding
_POS_TOL = 0.5e-6 + 1e-12
_QUAT_TOL = 0.5e-9 + 1e-15


def _record(T: int = 120, N: int = 3, seed: int = 0) -> RunRecord:
    rng = np.random.default_rng(seed)
    t = np.arange(T, dtype=np.int64) * 20_000_000 + 3 * 10**9
    eta = np.cumsum(rng.normal(scale=0.05, size=(T, N, 6)), axis=0)
    nu = rng.normal(size=(T, N, 6))
    q = quat_wxyz_from_euler(rng.normal(size=(T, 3)))
    return RunRecord(
        t_ns=t,
        vehicle_names=[f"auv{i}" for i in range(N)],
        eta=eta,
        nu=nu,
        bodies=[
            Body("object", rng.normal(size=(T, 3)), q, -1, "cylinder", (0.05, 0.6)),
            Body("auv0/link1", rng.normal(size=(T, 3)), q[::-1].copy(), 0, "box", (0.1, 0.05, 0.05)),
        ],
        spheres=[
            Sphere("rock", np.array([4.0, -2.0, 10.0]), 1.5, "obstacle"),
            Sphere("auv1/influence", rng.normal(size=(T, 3)), 3.0, "vehicle_influence"),
        ],
        series={
            "control/tau": rng.normal(size=(T, N * 6)),
            "estimator/depth": rng.normal(size=(T,)).astype(np.float32),
            "estimator/P": rng.normal(size=(T, 3, 3)),
        },
        series_columns={"control/tau": [f"{a}{i}" for i in range(N) for a in "XYZKMN"]},
        metadata={"study": "unit test", "seed": "0"},
        config={"dt": 0.02, "gains": [1, 2, 3]},
    )


def _assert_same_record(a: RunRecord, b: RunRecord) -> None:
    assert np.array_equal(a.t_ns, b.t_ns) and a.t_ns.dtype == b.t_ns.dtype == np.int64
    assert a.vehicle_names == b.vehicle_names
    assert np.array_equal(a.eta, b.eta)
    assert (a.nu is None) == (b.nu is None) and (a.nu is None or np.array_equal(a.nu, b.nu))
    assert sorted(a.series) == sorted(b.series)
    for k in a.series:
        assert a.series[k].dtype == b.series[k].dtype and a.series[k].shape == b.series[k].shape, k
        assert np.array_equal(a.series[k], b.series[k]), k
    assert a.series_columns == b.series_columns
    ba, bb = {x.name: x for x in a.bodies}, {x.name: x for x in b.bodies}
    assert sorted(ba) == sorted(bb)
    for k, x in ba.items():
        y = bb[k]
        assert np.array_equal(x.position, y.position) and np.array_equal(x.quat_wxyz, y.quat_wxyz)
        assert (x.parent_vehicle, x.shape, tuple(x.size)) == (y.parent_vehicle, y.shape, tuple(y.size))
    sa, sb = {x.name: x for x in a.spheres}, {x.name: x for x in b.spheres}
    assert sorted(sa) == sorted(sb)
    for k, x in sa.items():
        y = sb[k]
        assert np.array_equal(np.asarray(x.center), np.asarray(y.center)) and (x.radius, x.kind) == (y.radius, y.kind)
    assert a.metadata == b.metadata and a.config == b.config


@pytest.mark.parametrize("ros2", [False, True])
def test_round_trip_gives_the_same_arrays(tmp_path, ros2):
    rec = _record()
    path = write_run(tmp_path / "run.mcap", rec, ros2=ros2)
    _assert_same_record(rec, read_run(path))


def test_round_trip_without_nu_and_many_chunks(tmp_path):
    rec = _record(T=700, N=2, seed=3)
    rec.nu = None
    # a small chunk size forces many chunks, each block split across them
    path = write_run(tmp_path / "run.mcap", rec, chunk_size=8 << 10)
    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary.statistics.chunk_count > 20
    _assert_same_record(rec, read_run(path))


def test_every_foxglove_message_validates_against_its_schema_in_the_file(tmp_path):
    rec = _record(T=80)
    path = write_run(tmp_path / "run.mcap", rec, scene_period_s=0.5)
    validators, seen = {}, {}
    with open(path, "rb") as f:
        for schema, channel, message in make_reader(f).iter_messages():
            if channel.message_encoding != "json":
                continue
            assert schema.encoding == "jsonschema"
            v = validators.get(schema.id)
            if v is None:
                s = json.loads(schema.data)
                jsonschema.Draft7Validator.check_schema(s)
                v = validators[schema.id] = jsonschema.Draft7Validator(s)
            v.validate(json.loads(message.data))
            seen[schema.name] = seen.get(schema.name, 0) + 1
    n_frames = rec.n_vehicles + len(rec.bodies) + 1  # vehicles, bodies, the moving sphere
    assert seen["foxglove.FrameTransform"] >= n_frames * rec.n_steps
    assert seen["foxglove.PoseInFrame"] == rec.n_vehicles * rec.n_steps
    assert seen["foxglove.SceneUpdate"] >= 3  # 1.6 s of log at a 0.5 s period
    # the validation is not vacuous: the same schemas reject a bad nsec and a missing field
    ft = validators[next(i for i, v in validators.items() if v.schema["title"] == "foxglove.FrameTransform")]
    good = {"timestamp": {"sec": 1, "nsec": 2}, "parent_frame_id": "ned", "child_frame_id": "auv0",
            "translation": {"x": 0, "y": 0, "z": 0}, "rotation": {"x": 0, "y": 0, "z": 0, "w": 1}}
    ft.validate(good)
    with pytest.raises(jsonschema.ValidationError):
        ft.validate({**good, "timestamp": {"sec": 1, "nsec": 1_000_000_000}})
    with pytest.raises(jsonschema.ValidationError):
        ft.validate({k: v for k, v in good.items() if k != "rotation"})


def test_foxglove_topics_carry_the_poses_in_ned_with_xyzw_quaternions(tmp_path):
    rec = _record(T=50)
    topics = read_topics(write_run(tmp_path / "run.mcap", rec))
    tf = topics["/tf"]
    q = quat_wxyz_from_euler(rec.eta[..., 3:6])
    for i, name in enumerate(rec.vehicle_names):
        sel = (tf["child_frame_id"] == name) & (tf["parent_frame_id"] == "ned")
        assert sel.sum() == rec.n_steps
        assert np.array_equal(tf["log_time_ns"][sel], rec.t_ns)
        got = np.stack([tf[f"translation.{a}"][sel] for a in "xyz"], axis=1)
        np.testing.assert_allclose(got, rec.eta[:, i, :3], rtol=0, atol=_POS_TOL)
        got_q = np.stack([tf[f"rotation.{a}"][sel] for a in "xyzw"], axis=1)
        np.testing.assert_allclose(got_q, q[:, i][:, [1, 2, 3, 0]], rtol=0, atol=_QUAT_TOL)
        pose = topics[f"/{name}/pose"]
        assert set(pose["frame_id"]) == {"ned"}
        np.testing.assert_allclose(pose["pose.position.z"], rec.eta[:, i, 2], rtol=0, atol=_POS_TOL)
        np.testing.assert_array_equal(pose["timestamp.sec"] * 10**9 + pose["timestamp.nsec"], rec.t_ns)
    root = (tf["parent_frame_id"] == "world") & (tf["child_frame_id"] == "ned")
    assert root.any()
    # world is z up: world <- ned maps north to y, east to x, down to -z
    x, y, z, w = (tf[f"rotation.{a}"][root][0] for a in "xyzw")
    R = np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
                  [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
                  [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)]])
    np.testing.assert_allclose(R, [[0, 1, 0], [1, 0, 0], [0, 0, -1]], atol=1e-9)
    scene = topics["/scene"]["entities"][0]
    ids = {e["id"] for e in scene}
    assert {"hull/auv0", "body/object", "sphere/rock", "sphere/auv1/influence"} <= ids
    rock = next(e for e in scene if e["id"] == "sphere/rock")["spheres"][0]
    assert rock["size"]["x"] == 3.0 and rock["pose"]["position"] == {"x": 4.0, "y": -2.0, "z": 10.0}


def test_ros2_file_decodes_to_typed_messages(tmp_path):
    from mcap_ros2.decoder import DecoderFactory

    rec = _record(T=40, N=2)
    path = write_run(tmp_path / "run.mcap", rec, ros2=True)
    q = quat_wxyz_from_euler(rec.eta[..., 3:6])
    k = {name: 0 for name in rec.vehicle_names}
    types: dict[str, set[str]] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert "reliability: 1" in ch.metadata["offered_qos_profiles"]
            assert summary.schemas[ch.schema_id].encoding == "ros2msg"
        static = next(c for c in summary.channels.values() if c.topic == "/tf_static")
        assert "durability: 1" in static.metadata["offered_qos_profiles"]  # transient local, as tf2 wants
        for schema, channel, _, msg in reader.iter_decoded_messages():
            types.setdefault(schema.name, set()).add(channel.topic)
            name = channel.topic.split("/")[1]
            if schema.name == "geometry_msgs/msg/PoseStamped":
                i = rec.vehicle_names.index(name)
                j = k[name]
                k[name] += 1
                assert msg.header.frame_id == "ned"
                assert msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec == rec.t_ns[j]
                p, o = msg.pose.position, msg.pose.orientation
                assert (p.x, p.y, p.z) == tuple(rec.eta[j, i, :3])
                assert (o.w, o.x, o.y, o.z) == tuple(q[j, i])
            elif schema.name == "nav_msgs/msg/Odometry" and k[name] == 1:
                i = rec.vehicle_names.index(name)
                assert msg.child_frame_id == name
                tw = msg.twist.twist
                got = (tw.linear.x, tw.linear.y, tw.linear.z, tw.angular.x, tw.angular.y, tw.angular.z)
                assert got == tuple(rec.nu[0, i])
                assert len(msg.pose.covariance) == 36
            elif schema.name == "sensor_msgs/msg/Imu" and k[name] == 1:
                assert msg.header.frame_id == name
                assert msg.angular_velocity.x == rec.nu[0, rec.vehicle_names.index(name), 3]
            elif schema.name == "tf2_msgs/msg/TFMessage" and channel.topic == "/tf_static":
                (tr,) = msg.transforms
                assert (tr.header.frame_id, tr.child_frame_id) == ("world", "ned")
    assert types["geometry_msgs/msg/PoseStamped"] == {"/auv0/pose", "/auv1/pose"}
    assert types["nav_msgs/msg/Odometry"] == {"/auv0/odom", "/auv1/odom"}
    assert types["sensor_msgs/msg/Imu"] == {"/auv0/imu", "/auv1/imu"}
    assert types["tf2_msgs/msg/TFMessage"] == {"/tf", "/tf_static"}
    assert k == {name: rec.n_steps for name in rec.vehicle_names}


def test_imu_reads_one_g_up_at_rest_and_centripetal_in_a_turn(tmp_path):
    from hippojax.log import specific_force

    T = 50
    t = np.arange(T, dtype=np.int64) * 20_000_000
    eta = np.zeros((T, 1, 6))
    nu = np.zeros((T, 1, 6))
    f = specific_force(t, eta, nu, 9.81)
    np.testing.assert_allclose(f[:, 0], np.tile([0.0, 0.0, -9.81], (T, 1)), atol=1e-12)
    nu[:, 0, 0], nu[:, 0, 5] = 0.5, 0.2  # steady turn: a_b = w x v = (0, 0.1, 0)
    f = specific_force(t, eta, nu, 9.81)
    np.testing.assert_allclose(f[:, 0], np.tile([0.0, 0.1, -9.81], (T, 1)), atol=1e-12)


def test_quaternion_matches_the_zyx_rotation_matrix():
    rng = np.random.default_rng(1)
    rpy = rng.uniform(-3, 3, size=(200, 3))
    w, x, y, z = quat_wxyz_from_euler(rpy).T
    np.testing.assert_allclose(w * w + x * x + y * y + z * z, 1.0, atol=1e-14)
    for k in range(rpy.shape[0]):
        ph, th, ps = rpy[k]
        c, s = np.cos, np.sin
        R = np.array(  # Fossen (1.3), with the (2,1) erratum fixed: s_psi c_theta
            [[c(ps) * c(th), -s(ps) * c(ph) + c(ps) * s(th) * s(ph), s(ps) * s(ph) + c(ps) * c(ph) * s(th)],
             [s(ps) * c(th), c(ps) * c(ph) + s(ph) * s(th) * s(ps), -c(ps) * s(ph) + s(th) * s(ps) * c(ph)],
             [-s(th), c(th) * s(ph), c(th) * c(ph)]])
        a, b, cc, d = w[k], x[k], y[k], z[k]
        Rq = np.array([[1 - 2 * (cc * cc + d * d), 2 * (b * cc - d * a), 2 * (b * d + cc * a)],
                       [2 * (b * cc + d * a), 1 - 2 * (b * b + d * d), 2 * (cc * d - b * a)],
                       [2 * (b * d - cc * a), 2 * (cc * d + b * a), 1 - 2 * (b * b + cc * cc)]])
        np.testing.assert_allclose(Rq, R, atol=1e-12)


def test_fixed_point_numbers_are_valid_json_with_the_right_value():
    v = np.array([0.0, -0.0, 1.5, -1.5, -4e-7, 4e-7, 6e-7, -6e-7, 123456.7654321, -999999.9999994, 0.1 + 0.2])
    text = format_fixed(v, 6, 6)
    got = [json.loads(bytes(row).decode()) for row in text]
    np.testing.assert_allclose(got, np.round(v, 6), rtol=0, atol=1e-12)
    assert bytes(text[4]).decode().strip() == "0.000000"  # no "-0.000000" for a value that rounds to zero
    assert bytes(text[3]).decode().strip() == "-1.500000"
    assert format_fixed(np.array([7.0]), 0, 3).tobytes() == b"   7"
    with pytest.raises(ValueError, match="integer digits"):
        format_fixed(np.array([1e6]), 6, 6)
    with pytest.raises(ValueError, match="non-finite"):
        format_fixed(np.array([np.nan]), 6, 6)


def test_live_file_is_readable_after_a_timed_flush_without_close(tmp_path):
    path = tmp_path / "live.mcap"
    w = McapLogWriter(path, ["auv0", "auv1"], flush_interval_s=0.2)
    try:
        for k in range(10):
            w.write_state(k * 20_000_000, np.full((2, 6), 0.01 * k), np.zeros((2, 6)))
        w.write_series("control/u", 9 * 20_000_000, np.arange(4.0))
        time.sleep(0.6)  # no more writes: only the timer thread can close the chunk
        live = read_run(path)  # no summary yet: the linear reader
        assert live.n_steps == 10 and live.series["control/u"].shape == (10, 4)
        np.testing.assert_array_equal(live.eta[:, 0, 0], 0.01 * np.arange(10))
    finally:
        w.close()
    assert read_run(path).n_steps == 10


def test_writer_rejects_bad_input_naming_it(tmp_path):
    with McapLogWriter(tmp_path / "x.mcap", ["auv0"], timer=False) as w:
        with pytest.raises(ValueError, match=r"eta must be \(1, 1, 6\)"):
            w.write_states(np.array([0]), np.zeros((1, 2, 6)))
        with pytest.raises(TypeError, match="int nanoseconds"):
            w.write_states(np.array([0.5]), np.zeros((1, 1, 6)))
        with pytest.raises(ValueError, match="non-finite"):
            w.write_state(0, np.full((1, 6), np.nan))


def test_viz_rate_thins_the_viewing_topics_only(tmp_path):
    rec = _record(T=200)  # 4 s at 50 Hz, starting at 3 s
    path = write_run(tmp_path / "run.mcap", rec, viz_rate_hz=10.0)
    topics = read_topics(path, topics=["/auv0/pose", "/hippojax/eta"])
    t = topics["/auv0/pose"]["log_time_ns"]
    assert t.shape[0] == 40 and np.all(np.diff(t) == 100_000_000)  # one per 0.1 s of log time
    _assert_same_record(rec, read_run(path))  # the lossless topics keep every step


def test_number_fields_are_sized_to_the_block():
    from hippojax.log._encode import fit_digits

    assert fit_digits([0.0, -0.4], 6, 6) == 1
    assert fit_digits([9.9999994], 6, 6) == 1 and fit_digits([9.9999996], 6, 6) == 2  # rounds up to 10
    assert fit_digits([-62.04, 3.0], 6, 6) == 2 and fit_digits([599], 0, 10) == 3
    assert fit_digits([1e9], 6, 6) == 6  # too big: format_fixed raises on it
    with pytest.raises(ValueError, match="integer digits"):
        format_fixed(np.array([1e9]), 6, fit_digits([1e9], 6, 6))
    for v in (np.array([-62.049126, 0.5, 99.25]), np.array([0.0, -1e-7])):
        text = bytes(format_fixed(v, 6, fit_digits(v, 6, 6)).reshape(-1)).decode()
        width = len(text) // v.size
        parsed = [float(text[i * width:(i + 1) * width]) for i in range(v.size)]
        np.testing.assert_allclose(parsed, v, atol=_POS_TOL)
