"""The viewer without a browser: geometry, poses on the server, follow, export, CLI, bad input."""

from __future__ import annotations

import ast
import os
import signal
import socket
import subprocess
import sys
import threading
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
import viser.transforms as vtf
from _records import swarm_record, transport_record

from hippojax.log import McapLogWriter, write_run
from hippojax.log._record import Body, RunRecord, Sphere
from hippojax.viz import Viewer, cli, eta_to_wxyz, export_static, ned_to_world
from hippojax.viz import _geometry as g
from hippojax.viz._scene import BIG_SWARM_NEAR_M, DETAIL_MAX, _nose_colors, axes_segments, surface_grid, world_in_lines

ROOT = Path(__file__).resolve().parents[2]
# Poses travel as float32 to the browser: ~1e-7 relative on metres-scale values.
_F32_TOL = 1e-5


def _rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])


def _ry(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])


def _rx(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1, 0, 0], [0, c, -s], [0, s, c]])


def test_eta_to_wxyz_is_the_zyx_rotation():
    rng = np.random.default_rng(1)
    eta = np.concatenate([rng.normal(size=(50, 3)), rng.uniform(-3, 3, size=(50, 3))], 1)
    eta[:, 4] = rng.uniform(-1.5, 1.5, 50)  # pitch inside (-pi/2, pi/2)
    q = eta_to_wxyz(eta)
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    for e, qk in zip(eta, q):
        R = _rz(e[5]) @ _ry(e[4]) @ _rx(e[3])  # n_R_b, thesis (1.3) with the (2,1) erratum fixed
        np.testing.assert_allclose(vtf.SO3(qk).as_matrix(), R, atol=1e-12)
        # viser's own roll-pitch-yaw constructor agrees (sign of q aside).
        q_v = vtf.SO3.from_rpy_radians(e[3], e[4], e[5]).wxyz
        assert min(np.abs(q_v - qk).max(), np.abs(q_v + qk).max()) < 1e-12


def test_ned_root_draws_down_as_down():
    root = vtf.SO3(np.array(g.NED_ROOT_WXYZ))
    np.testing.assert_allclose(root.apply(np.array([0.0, 0.0, 1.0])), [0, 0, -1], atol=1e-12)  # down -> -z (up is +z)
    np.testing.assert_allclose(root.apply(np.array([1.0, 0.0, 0.0])), [1, 0, 0], atol=1e-12)  # north stays +x
    np.testing.assert_allclose(root.apply(np.array([0.0, 1.0, 0.0])), [0, -1, 0], atol=1e-12)  # east -> -y
    p = np.array([[1.0, 2.0, 3.0]])
    np.testing.assert_allclose(ned_to_world(p), root.apply(p), atol=1e-12)


def _signed_volume(v, f):
    a, b, c = (v[f[:, k]].astype(np.float64) for k in range(3))
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0


@pytest.mark.parametrize(
    "mesh, volume, rtol",
    [
        (g.unit_box(), 1.0, 1e-9),
        (g.unit_cylinder(64), np.pi * 0.25 * 4, 0.01),  # radius 1, length 1
        (g.unit_icosphere(3), 4 / 3 * np.pi, 0.01),
        # FeelHippo hull cylinder L = 0.35, R = 0.105 plus a small nose and fin: a bit above pi R^2 L.
        (g.hull_mesh(), np.pi * 0.105**2 * 0.35, 0.25),
    ],
)
def test_meshes_are_closed_and_outward(mesh, volume, rtol):
    v, f = mesh
    assert f.max() < len(v)
    # Outward winding gives a positive signed volume equal to the solid's volume.
    np.testing.assert_allclose(_signed_volume(v, f), volume, rtol=rtol)


def test_low_poly_hull_matches_the_full_hull():
    v, f = g.hull_mesh_low()
    fv, _ = g.hull_mesh()
    assert len(f) == 16 and f.max() < len(v)  # a few dozen triangles at most: the point of it
    # The body (all but the two fin faces) is closed and outward: four-sided prism 2 R^2 x 0.8 L,
    # plus the nose pyramid 2 R^2 x (0.2 L + 0.35 R) / 3.
    L, R = g.HULL_LENGTH_M, g.HULL_RADIUS_M
    np.testing.assert_allclose(_signed_volume(v, f[:14]), 2 * R**2 * (0.8 * L + (0.2 * L + 0.35 * R) / 3), rtol=1e-5)
    # Same length, nose (+x) and fin on top (-z in b) as the full hull, so heading and roll read alike.
    np.testing.assert_allclose([v[:, 0].min(), v[:, 0].max()], [fv[:, 0].min(), fv[:, 0].max()], atol=1e-6)
    assert v[:, 2].min() < -1.5 * R and fv[:, 2].min() < -1.5 * R
    assert v[np.argmin(v[:, 2]), 0] < 0  # the fin is at the rear


def test_surface_grid_lies_on_the_surface():
    pts, cols = surface_grid(np.array([3.0, -2.0]), 10.0, 1.0)
    assert pts.shape[1:] == (2, 3) and cols.shape == pts.shape and cols.dtype == np.uint8
    np.testing.assert_allclose(pts[..., 2], 0.0)  # z = 0 in n: the sea surface
    np.testing.assert_allclose([pts[..., 0].min(), pts[..., 0].max()], [-2.0, 8.0])
    np.testing.assert_allclose([pts[..., 1].min(), pts[..., 1].max()], [-7.0, 3.0])
    assert len(pts) == 2 * 11  # 11 lines each way, 1 m apart


@pytest.fixture
def viewer():
    v = Viewer([transport_record(seed=0), transport_record(n_vehicles=3, seed=2)])
    yield v
    v.close()


def test_set_time_poses_every_node(viewer):
    rec = viewer.record
    for i in (0, 17, rec.n_steps - 1):
        viewer.set_time(i)
        assert viewer.time_index == i
        p, q = viewer.vehicle_poses()
        np.testing.assert_allclose(p, rec.eta[i, :, :3], atol=_F32_TOL)
        np.testing.assert_allclose(q, eta_to_wxyz(rec.eta[i]), atol=_F32_TOL)
        scene = viewer._scene
        bodies = {grp.shape: grp for grp in scene.body_groups}
        np.testing.assert_allclose(bodies["box"].handle.batched_positions[0], rec.bodies[0].position[i], atol=_F32_TOL)
        infl = {sg.kind: sg for sg in scene.sphere_groups}["vehicle_influence"]
        np.testing.assert_allclose(infl.handle.batched_positions, rec.eta[i, :, :3], atol=_F32_TOL)
        np.testing.assert_allclose(infl.handle.batched_scales, 0.6, atol=_F32_TOL)
    viewer.set_time(-5)
    assert viewer.time_index == 0
    viewer.set_time(10**9)
    assert viewer.time_index == rec.n_steps - 1


def test_points_style_sends_the_same_poses(viewer):
    rec = viewer.record
    viewer.set_time(30)
    hull_p, hull_q = viewer.vehicle_poses()
    viewer.set_vehicle_style("points")
    assert (
        viewer.vehicle_style == "points" and viewer._scene.vehicle_points.visible and not viewer._scene.vehicles.visible
    )
    p, q = viewer.vehicle_poses()
    np.testing.assert_allclose(p, rec.eta[30, :, :3], atol=_F32_TOL)
    # Points carry heading and pitch (roll is zero in this record), so the attitude comes back.
    np.testing.assert_allclose(np.abs(np.sum(q * hull_q, axis=1)), 1.0, atol=1e-5)
    viewer.set_time(31)
    np.testing.assert_allclose(viewer.vehicle_poses()[0], rec.eta[31, :, :3], atol=_F32_TOL)
    # The hidden hulls were not sent meanwhile.
    np.testing.assert_allclose(viewer._scene.vehicles.batched_positions, hull_p, atol=0)
    with pytest.raises(ValueError, match="vehicle_style"):
        viewer.set_vehicle_style("ghosts")


def test_auto_style_picks_points_for_big_swarms():
    with Viewer(swarm_record(n_vehicles=300, n_steps=5)) as big, Viewer(transport_record()) as small:
        assert big.vehicle_style == "points" and small.vehicle_style == "hulls"
        assert not big._gui_paths.value and small._gui_paths.value  # paths start hidden for big swarms too
        assert not big._gui_show_folder.visible and small._gui_show_folder.visible  # no spheres, no box
        # The large-swarm policy is applied and said in the GUI; small runs keep the detailed hull.
        assert big._scene.low_poly and not small._scene.low_poly
        assert big._gui_large.visible and not small._gui_large.visible
        assert "300 > 200" in big._gui_large.content and "16 triangles" in big._gui_large.content
        # Poses go out at the same rate whatever the count: a lower rate would cap the frames that show motion.
        assert big._tick_hz() == small._tick_hz() == 60.0
        sc = big._scene
        assert len(sc.vehicle_points.points) == 300 and len(sc.nose_points.points) == DETAIL_MAX
        np.testing.assert_allclose(sc.vehicle_points.points, big.record.eta[sc.index, :, :3], atol=_F32_TOL)
        # The nose is the lighter point, in the vehicle's own colour.
        body = sc.vehicle_points.colors.astype(int)[sc.near_idx]
        nose = sc.nose_points.colors.astype(int)
        assert (nose >= body).all() and (nose > body).any()
        # The big swarm's axes are lines in the surface node (no frame mesh); the small run keeps viser's frame.
        assert world_in_lines(300) and not world_in_lines(4)
        nodes_big, nodes_small = big.server.scene._handle_from_node_name, small.server.scene._handle_from_node_name
        assert not nodes_big["/ned/axes"].show_axes and nodes_small["/ned/axes"].show_axes
        ap, _ = axes_segments()
        seg_big, seg_small = nodes_big["/ned/surface"].points, nodes_small["/ned/surface"].points
        np.testing.assert_allclose(seg_big[-3:], ap)  # the three axes close the grid's segments
        np.testing.assert_allclose(seg_small[..., 2], 0.0)  # the small run's surface node is only the grid
        # The big swarm's near plane clips viser's background quad (1 m ahead); small runs keep the default.
        assert big.server.initial_camera.near == BIG_SWARM_NEAR_M > 1.0
        assert small.server.initial_camera.near < 0.1


def test_noses_go_to_the_vehicles_nearest_the_camera():
    rec = swarm_record(n_vehicles=300, n_steps=5)
    with Viewer(rec) as v:
        sc = v._scene
        eta = rec.eta[sc.index]
        for cam in (np.array([-5.0, -5.0, -4.0]), np.array([30.0, 30.0, -2.0])):
            sc.set_camera(cam)
            sc.show(sc.index)
            d = np.linalg.norm(eta[:, :3] - cam, axis=1)
            assert len(sc.near_idx) == DETAIL_MAX
            assert d[sc.near_idx].max() <= np.delete(d, sc.near_idx).min()  # the nearest, and only them
            # Each nose is half a hull ahead of its vehicle, along the heading.
            psi = eta[sc.near_idx, 5]
            ahead = np.stack([np.cos(psi), np.sin(psi), np.zeros_like(psi)], 1) * 0.5 * g.HULL_LENGTH_M
            np.testing.assert_allclose(sc.nose_points.points, eta[sc.near_idx, :3] + ahead, atol=_F32_TOL)
            np.testing.assert_allclose(sc.nose_points.colors, _nose_colors(sc.colors[sc.near_idx]), atol=0)
        # Poses: attitude where a nose was drawn, NaN where not (it was not sent).
        p, q = v.vehicle_poses()
        np.testing.assert_allclose(p, eta[:, :3], atol=_F32_TOL)
        has = np.zeros(300, bool)
        has[sc.near_idx] = True
        assert np.isfinite(q[has]).all() and np.isnan(q[~has]).all()
        np.testing.assert_allclose(np.abs(np.sum(q[has] * eta_to_wxyz(eta[has]), 1)), 1.0, atol=1e-5)


def test_hulls_near_the_camera_points_far():
    rec = swarm_record(n_vehicles=300, n_steps=5)
    with Viewer(rec, vehicle_style="hulls") as v:
        sc = v._scene
        cam = np.array([30.0, -5.0, -3.0])
        sc.set_camera(cam)
        v.set_time(3)
        eta = rec.eta[3]
        d = np.linalg.norm(eta[:, :3] - cam, axis=1)
        near, far = sc.near_idx, sc.far_idx
        assert len(near) == DETAIL_MAX and len(far) == 300 - DETAIL_MAX
        assert np.union1d(near, far).tolist() == list(range(300))
        assert d[near].max() <= d[far].min()  # hulls for the nearest, points for the rest
        assert sc.vehicles.visible and sc.far_points.visible and not sc.vehicle_points.visible
        np.testing.assert_allclose(sc.vehicles.batched_positions, eta[near, :3], atol=_F32_TOL)
        np.testing.assert_allclose(sc.far_points.points, eta[far, :3], atol=_F32_TOL)
        # Each vehicle keeps its colour, whether hull or point.
        np.testing.assert_array_equal(sc.vehicles.batched_colors, sc.colors[near])
        np.testing.assert_array_equal(sc.far_points.colors, sc.colors[far])
        p, q = v.vehicle_poses()
        np.testing.assert_allclose(p, eta[:, :3], atol=_F32_TOL)
        np.testing.assert_allclose(np.abs(np.sum(q[near] * eta_to_wxyz(eta[near]), 1)), 1.0, atol=1e-5)
        assert np.isnan(q[far]).all()  # a bare point carries no attitude
        # Switching to points after the near set moved sends the noses' colours for the new set.
        sc.set_camera(np.array([0.0, 15.0, -3.0]))
        v.set_vehicle_style("points")
        np.testing.assert_allclose(sc.nose_points.colors, _nose_colors(sc.colors[sc.near_idx]), atol=0)
        assert not sc.far_points.visible and sc.vehicle_points.visible


def test_axes_segments_are_n_e_d():
    pts, cols = axes_segments(0.5)
    np.testing.assert_allclose(pts[:, 0], 0.0)
    np.testing.assert_allclose(pts[:, 1], 0.5 * np.eye(3))  # N, E, D in n
    assert cols[0, 0].argmax() == 0 and cols[1, 0].argmax() == 1 and cols[2, 0].argmax() == 2  # red, green, blue


def test_scenarios_switch_with_their_vehicle_counts(viewer):
    viewer.set_scenario(1)
    assert viewer.scenario == 1 and viewer.record.n_vehicles == 3
    viewer.set_time(5)
    np.testing.assert_allclose(viewer.vehicle_poses()[0], viewer.records[1].eta[5, :, :3], atol=_F32_TOL)
    with pytest.raises(IndexError, match="scenario 2"):
        viewer.set_scenario(2)


def test_play_advances_at_the_chosen_speed(viewer):
    viewer.set_time(0)
    viewer.play(speed=5.0)
    time.sleep(1.0)
    viewer.pause()
    i = viewer.time_index
    # 5x real time over ~1 s of 0.1 s steps: ~50 steps (scheduling jitter on a loaded machine aside).
    assert 25 <= i <= 60, i
    time.sleep(0.3)
    assert viewer.time_index == i
    assert viewer._gui_time.value == i  # the slider, which follows playback at a few Hz, shows where it stopped


def test_binds_localhost_on_a_free_port_and_close_frees_it():
    with Viewer(transport_record()) as a, Viewer(transport_record()) as b:
        assert a.port != b.port and a.port > 0
        assert a.url == f"http://127.0.0.1:{a.port}/"
        with urllib.request.urlopen(a.url, timeout=10) as r:
            assert r.status == 200 and b"<html" in r.read().lower()
        port = a.port
    s = socket.socket()
    s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    s.bind(("127.0.0.1", port))  # free again after close
    s.close()


def test_bad_records_are_named():
    rec = transport_record()
    with pytest.raises(ValueError, match="at least one"):
        Viewer([])
    eta = rec.eta.copy()
    eta[7, 2, 1] = np.nan
    bad = RunRecord(t_ns=rec.t_ns, vehicle_names=rec.vehicle_names, eta=eta)
    with pytest.raises(ValueError, match=r"records\[0\]: eta is not finite at step 7, vehicle 'auv2'"):
        Viewer(bad)
    body = Body("link", np.zeros((3, 3)), np.tile([1.0, 0, 0, 0], (3, 1)), 0, "cylinder", (0.1, 1.0))
    bad = RunRecord(t_ns=rec.t_ns, vehicle_names=rec.vehicle_names, eta=rec.eta, bodies=[body])
    with pytest.raises(ValueError, match="body 'link' needs position"):
        export_static(bad, "/nonexistent-never-written")
    sph = Sphere("s", np.zeros(3), -1.0)
    bad = RunRecord(t_ns=rec.t_ns, vehicle_names=rec.vehicle_names, eta=rec.eta, spheres=[sph])
    with pytest.raises(ValueError, match="radius must be > 0"):
        Viewer(bad)
    with pytest.raises(TypeError, match="RunRecord"):
        Viewer([{"eta": rec.eta}])


def _truncated(rec: RunRecord, n: int) -> RunRecord:
    return RunRecord(t_ns=rec.t_ns[:n], vehicle_names=rec.vehicle_names, eta=rec.eta[:n])


def _wait(cond, timeout_s, what):
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout_s:
        if cond():
            return
        time.sleep(0.02)
    raise AssertionError(f"timed out waiting for {what}")


def test_follow_a_callable_shows_the_newest_step():
    full = transport_record()
    state = {"n": 10, "calls": 0}

    def source():
        state["calls"] += 1
        if state["calls"] == 3:
            raise OSError("writer busy")  # a failed poll is retried, not fatal
        return _truncated(full, state["n"])

    with Viewer(_truncated(full, 5)) as v:
        v.follow(source, interval_s=0.05)
        _wait(lambda: v.record.n_steps == 10 and v.time_index == 9, 10, "the first poll")
        state["n"] = 120
        _wait(lambda: v.record.n_steps == 120 and v.time_index == 119, 10, "the grown record")
        np.testing.assert_allclose(v.vehicle_poses()[0], full.eta[119, :, :3], atol=_F32_TOL)
        v.stop_follow()
        calls = state["calls"]
        state["n"] = 150
        time.sleep(0.3)
        assert state["calls"] == calls and v.record.n_steps == 120


def test_follow_a_growing_mcap(tmp_path):
    rec = transport_record(n_steps=60)
    path = tmp_path / "live.mcap"
    with McapLogWriter(path, rec.vehicle_names, flush_interval_s=0.05) as w:
        w.write_states(rec.t_ns[:10], rec.eta[:10])
        w.flush()
        from hippojax.log import read_run

        with Viewer(read_run(path)) as v:
            assert v.record.n_steps == 10
            v.follow(path, interval_s=0.05)
            for k in range(10, 60, 10):
                w.write_states(rec.t_ns[k : k + 10], rec.eta[k : k + 10])
                w.flush()
                _wait(lambda k=k: v.time_index == k + 9, 15, f"{k + 10} steps read back and shown")
            assert v.record.n_steps == 60
            np.testing.assert_allclose(v.vehicle_poses()[0], rec.eta[59, :, :3], atol=_F32_TOL)


def test_export_static_layout(tmp_path):
    recs = [transport_record(seed=0), transport_record(seed=1)]
    out = export_static(recs, tmp_path / "site", max_frames=20)
    assert out == tmp_path / "site"
    assert (out / "viser-client" / "index.html").is_file()
    index = (out / "index.html").read_text()
    for k in range(2):
        assert (out / f"scenario_{k:03d}.viser").stat().st_size > 1000
        assert f"viser-client/?playbackPath=../scenario_{k:03d}.viser" in index
    small = (out / "scenario_000.viser").stat().st_size
    export_static(recs[0], tmp_path / "big", max_frames=150)
    # Each frame carries every pose (compressed), so more frames make a bigger recording.
    assert (tmp_path / "big" / "scenario_000.viser").stat().st_size > 1.5 * small


def test_no_jax_in_viz():
    for path in (ROOT / "hippojax" / "viz").glob("*.py"):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module]
            assert not any(n == "jax" or n.startswith("jax.") for n in names), f"{path.name} imports {names}"


def _cli(*argv: str):
    import argparse

    p = argparse.ArgumentParser()
    cli.add_arguments(p)
    return cli.run(p.parse_args(list(argv)))


def test_cli_missing_and_corrupt_files_fail_in_one_line(tmp_path, capsys):
    assert _cli(str(tmp_path / "nope.mcap")) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "no such file" in err and "Traceback" not in err
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(os.urandom(4096))
    assert _cli(str(bad)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("hippojax view: error:") and "Traceback" not in err
    half = tmp_path / "half.mcap"
    write_run(tmp_path / "whole.mcap", transport_record())
    half.write_bytes((tmp_path / "whole.mcap").read_bytes()[:40])
    assert _cli(str(half)) == 2
    assert capsys.readouterr().err.count("\n") == 1


def test_cli_export_from_an_mcap(tmp_path, capsys):
    path = write_run(tmp_path / "run.mcap", transport_record())
    assert _cli(str(path), "--export", str(tmp_path / "site")) == 0
    assert (tmp_path / "site" / "scenario_000.viser").stat().st_size > 1000
    assert "static viewer written" in capsys.readouterr().out


def test_cli_serves_an_mcap_until_interrupted(tmp_path):
    path = write_run(tmp_path / "run.mcap", swarm_record(n_vehicles=20, n_steps=50))
    env = dict(os.environ, PYTHONPATH=str(ROOT))
    proc = subprocess.Popen(
        [sys.executable, "-m", "hippojax.viz.cli", str(path)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=ROOT,
    )  # fmt: skip
    try:
        line = ""
        killer = threading.Timer(60, proc.kill)
        killer.start()
        line = proc.stdout.readline()
        killer.cancel()
        assert line.startswith("hippojax viewer: http://127.0.0.1:"), line + proc.stderr.read()
        url = line.split()[-1]
        with urllib.request.urlopen(url, timeout=10) as r:
            assert r.status == 200
        proc.send_signal(signal.SIGINT)
        assert proc.wait(timeout=20) == 0
        assert "Traceback" not in proc.stderr.read()
    finally:
        if proc.poll() is None:
            proc.kill()


def test_export_index_escapes_metadata(tmp_path):
    rec = transport_record()
    rec.metadata["scenario"] = "<b>x</b>"
    export_static(rec, tmp_path, max_frames=2)
    html = (tmp_path / "index.html").read_text()
    assert "&lt;b&gt;x&lt;/b&gt;" in html and "<b>x</b>" not in html  # escaped, never injected
