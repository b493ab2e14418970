"""``solver export``: each format read back by a reader written here from the format's own
definition (not from the exporter's code), against the run's ``trajectory/samples.csv``."""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from solver.cli import main

# --- Crazyswarm2's uav_trajectory CSV, from its definition -------------------------------------
# a header; per row a piece: Duration, then x^0..x^7, y^0..y^7, z^0..z^7, yaw^0..yaw^7 (ascending
# powers of the piece's own time in seconds).
UAV_COLUMNS = ["Duration"] + [f"{axis}^{j}" for axis in ("x", "y", "z", "yaw") for j in range(8)]


def read_uav_trajectory(path) -> np.ndarray:
    lines = path.read_text().splitlines()
    assert lines[0].split(",") == UAV_COLUMNS
    rows = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    assert rows.shape[1] == 33
    return rows


def eval_uav(rows: np.ndarray, u: np.ndarray, r: int = 0) -> np.ndarray:
    """The r-th derivative (k, 4) of x, y, z, yaw at times u (k,) from the trajectory's start."""
    ends = np.cumsum(rows[:, 0])
    k = np.minimum(np.searchsorted(ends, u, side="right"), len(rows) - 1)
    local = u - (ends[k] - rows[k, 0])
    out = np.zeros((len(u), 4))
    for axis in range(4):
        c = rows[k, 1 + 8 * axis : 9 + 8 * axis]
        for j in range(r, 8):
            out[:, axis] += c[:, j] * math.perm(j, r) * local ** (j - r)
    return out


@pytest.fixture(scope="module")
def run(sanity_shared):
    _, out, _ = sanity_shared
    samples = pd.read_csv(out / "trajectory" / "samples.csv", dtype={"drone": str})
    return out, samples


def _export(run_folder, tmp_path, *args) -> tuple[pd.DataFrame, object]:
    dest = tmp_path / "exp"
    assert main(["export", str(run_folder), "--out", str(dest), *args]) == 0
    return pd.read_csv(dest / "index.csv", dtype={"drone": str}), dest


def test_crazyswarm_files_reproduce_the_verified_trajectory(run, tmp_path):
    out, samples = run
    index, dest = _export(out, tmp_path, "--format", "crazyswarm")
    assert (index["pieces"] <= 31).all() and index["file"].is_unique
    assert sorted(index["file"]) == sorted(p.name for p in dest.glob("*.csv") if p.name != "index.csv")
    for drone, rows in samples.groupby("drone"):
        uploads = index[index["drone"] == drone].sort_values("upload")
        assert len(uploads) > 1  # the sanity flights are longer than a Crazyflie holds
        starts = uploads["start_s"].to_numpy()
        # consecutive uploads join: each starts where the last ended
        np.testing.assert_allclose(starts[1:], (starts + uploads["duration_s"].to_numpy())[:-1], atol=1e-9)
        t = rows["t"].to_numpy()
        assert abs(starts[0] - t[0]) < 1e-9
        assert abs(starts[-1] + uploads["duration_s"].to_numpy()[-1] - t[-1]) < 1e-9
        for (_, up), start in zip(uploads.iterrows(), starts):
            pieces = read_uav_trajectory(dest / up["file"])
            assert len(pieces) == up["pieces"] and abs(pieces[:, 0].sum() - up["duration_s"]) < 1e-9
            inside = (t >= start - 1e-12) & (t <= start + up["duration_s"] + 1e-12)
            u = t[inside] - start
            p, v = eval_uav(pieces, u, 0), eval_uav(pieces, u, 1)
            np.testing.assert_allclose(p[:, :3], rows[["x", "y", "z"]].to_numpy()[inside], atol=1e-6, rtol=0)
            np.testing.assert_allclose(v[:, :3], rows[["vx", "vy", "vz"]].to_numpy()[inside], atol=1e-6, rtol=0)
            assert (pieces[:, 25:] == 0).all()  # yaw 0


def test_the_memory_rule_splits_a_40_piece_flight_into_uploads_that_fit(run, tmp_path):
    from solver.export.crazyswarm import format_rows, uploads
    from solver.stages.trajectory.model import DroneTrajectory

    rng = np.random.default_rng(3)
    breaks = np.concatenate([[2.0], 2.0 + np.cumsum(rng.uniform(0.01, 1.0, 40))])
    tr = DroneTrajectory("X", breaks, rng.normal(size=(40, 8, 3)), float("nan"), "smooth", 0.0)
    from solver.export.crazyswarm import crazyswarm_rows

    table, _ = crazyswarm_rows(tr, "zero")
    parts = uploads(40, 31)
    assert [b - a for a, b in parts] == [20, 20]
    t = np.linspace(breaks[0], breaks[-1], 1001)
    got = np.zeros((len(t), 3))
    for a, b in parts:
        path = tmp_path / f"part{a}.csv"
        path.write_text(format_rows(table[a:b]))
        pieces = read_uav_trajectory(path)
        assert len(pieces) <= 31
        inside = (t >= breaks[a]) & (t <= breaks[b])
        got[inside] = eval_uav(pieces, t[inside] - breaks[a])[:, :3]
    np.testing.assert_allclose(got, tr.evaluate(t), atol=1e-9, rtol=1e-12)
    # through the command line: at most the pieces asked for, as even as can be
    index, _ = _export(run[0], tmp_path, "--format", "crazyswarm", "--max-pieces", "40")
    for _, rows in index.groupby("drone"):
        assert rows["pieces"].max() <= 40 and rows["pieces"].max() - rows["pieces"].min() <= 1


def test_yaw_along_the_flight_is_the_direction_of_flight(run, tmp_path):
    out, samples = run
    index, dest = _export(out, tmp_path, "--format", "crazyswarm", "--yaw", "heading")
    for drone, rows in samples.groupby("drone"):
        v = rows[["vx", "vy"]].to_numpy()
        t = rows["t"].to_numpy()
        fast = np.hypot(v[:, 0], v[:, 1]) >= 0.5
        for _, up in index[index["drone"] == drone].iterrows():
            pieces = read_uav_trajectory(dest / up["file"])
            inside = (t >= up["start_s"]) & (t <= up["start_s"] + up["duration_s"]) & fast
            yaw = eval_uav(pieces, t[inside] - up["start_s"])[:, 3]
            want = np.arctan2(v[inside, 1], v[inside, 0])
            assert np.abs(np.angle(np.exp(1j * (yaw - want)))).max() < 1e-3


def test_setpoints_are_the_trajectory_in_ned_and_enu(run, tmp_path):
    out, samples = run
    index, dest = _export(out, tmp_path, "--format", "setpoints", "--rate", "20", "--yaw", "heading")
    enu_index, enu = _export(out, tmp_path / "enu", "--format", "setpoints", "--rate", "20", "--frame", "enu")
    for drone, rows in samples.groupby("drone"):
        ned = pd.read_csv(dest / index.set_index("drone").loc[drone, "file"])
        assert list(ned.columns) == [
            "t_s", "north_m", "east_m", "down_m", "v_north_m_s", "v_east_m_s", "v_down_m_s",
            "a_north_m_s2", "a_east_m_s2", "a_down_m_s2", "yaw_rad",
        ]
        # at 20 Hz the setpoints fall on the samples' times (every 0.05 s from the departure)
        np.testing.assert_allclose(ned["t_s"], rows["t"], atol=1e-9)
        # NED from ENU: north = y, east = x, down = -z
        for n, e, d, (x, y, z) in (("north_m", "east_m", "down_m", ("x", "y", "z")),
                                   ("v_north_m_s", "v_east_m_s", "v_down_m_s", ("vx", "vy", "vz")),
                                   ("a_north_m_s2", "a_east_m_s2", "a_down_m_s2", ("ax", "ay", "az"))):
            np.testing.assert_allclose(ned[n], rows[y], atol=1e-6, rtol=0)
            np.testing.assert_allclose(ned[e], rows[x], atol=1e-6, rtol=0)
            np.testing.assert_allclose(ned[d], -rows[z], atol=1e-6, rtol=0)
        # PX4's yaw: from north, clockwise, so atan2(v_east, v_north)
        fast = np.hypot(ned["v_north_m_s"], ned["v_east_m_s"]).to_numpy() >= 0.5
        want = np.arctan2(ned["v_east_m_s"], ned["v_north_m_s"]).to_numpy()
        assert np.abs(np.angle(np.exp(1j * (ned["yaw_rad"].to_numpy() - want))))[fast].max() < 1e-9
        assert (np.abs(ned["yaw_rad"]) <= math.pi + 1e-12).all()
        e = pd.read_csv(enu / f"{drone}.csv")
        assert list(e.columns)[:4] == ["t_s", "east_m", "north_m", "up_m"]
        np.testing.assert_allclose(e[["east_m", "north_m", "up_m"]], rows[["x", "y", "z"]], atol=1e-6, rtol=0)
        assert (e["yaw_rad"] == 0).all()
    assert (enu_index["setpoints"] == index["setpoints"]).all()


# --- WGS 84, written here: geodetic -> ECEF -> local ENU (the exporter goes the other way) ------
def _to_enu(lat, lon, h, origin):
    a, f = 6378137.0, 1 / 298.257223563
    e2 = f * (2 - f)

    def ecef(la, lo, hh):
        la, lo = np.radians(la), np.radians(lo)
        n = a / np.sqrt(1 - e2 * np.sin(la) ** 2)
        return np.array([(n + hh) * np.cos(la) * np.cos(lo), (n + hh) * np.cos(la) * np.sin(lo),
                         (n * (1 - e2) + hh) * np.sin(la)])

    d = ecef(lat, lon, h) - ecef(*origin)
    la, lo = np.radians(origin[0]), np.radians(origin[1])
    east = -np.sin(lo) * d[0] + np.cos(lo) * d[1]
    north = -np.sin(la) * np.cos(lo) * d[0] - np.sin(la) * np.sin(lo) * d[1] + np.cos(la) * d[2]
    up = np.cos(la) * np.cos(lo) * d[0] + np.cos(la) * np.sin(lo) * d[1] + np.sin(la) * d[2]
    return np.array([east, north, up])


@pytest.mark.parametrize("origin", [(47.3977, 8.5456, 488.0), (-33.9, 151.2, 0.0), (64.1, -21.9, 30.0)])
def test_geodetic_positions_are_exact(origin):
    from solver.export.geodetic import enu_to_geodetic

    rng = np.random.default_rng(1)
    enu = rng.uniform([-5000, -5000, 0], [5000, 5000, 500], size=(50, 3))
    geo = enu_to_geodetic(enu, *origin)
    back = np.array([_to_enu(la, lo, h, origin) for la, lo, h in geo])
    np.testing.assert_allclose(back, enu, atol=1e-6, rtol=0)
    # 1 km north of a point on the equator is 0.0090437 degrees of latitude
    assert enu_to_geodetic(np.array([[0.0, 1000.0, 0.0]]), 0.0, 0.0, 0.0)[0, 0] == pytest.approx(0.0090437, abs=1e-7)


def test_a_qgroundcontrol_plan_parses_and_flies_the_key_points_as_timed(run, tmp_path):
    out, _ = run
    origin = (47.3977, 8.5456, 488.0)
    index, dest = _export(out, tmp_path, "--format", "qgc", "--origin", ",".join(map(str, origin)), "--tolerance", "0")
    table = pd.read_csv(out / "trajectory" / "timetable.csv", dtype={"drone": str})
    for _, row in index.iterrows():
        plan = json.loads((dest / row["file"]).read_text())
        # the fields QGroundControl requires of a plan file, its mission and its items
        assert plan["fileType"] == "Plan" and plan["version"] == 1 and isinstance(plan["groundStation"], str)
        assert plan["geoFence"]["version"] == 2 and plan["rallyPoints"]["version"] == 2
        mission = plan["mission"]
        assert mission["version"] == 2 and isinstance(mission["firmwareType"], int)
        assert len(mission["plannedHomePosition"]) == 3 and mission["items"]
        for n, item in enumerate(mission["items"], start=1):
            assert item["type"] == "SimpleItem" and item["doJumpId"] == n and item["autoContinue"] is True
            assert isinstance(item["command"], int) and isinstance(item["frame"], int) and len(item["params"]) == 7
        assert "timing" in plan["solver_note"]["note"]
        # every waypoint is a key point; the whole timed flight: hold at the start until the
        # departure, each leg at the speed set, each hover held
        keys = table[table["drone"] == row["drone"]].sort_values("k")
        pts = keys[["x", "y", "z"]].to_numpy()
        clock, speed, last = 0.0, None, None
        for item in mission["items"]:
            if item["command"] == 178:  # MAV_CMD_DO_CHANGE_SPEED
                speed = item["params"][1]
                continue
            lat, lon, rel = item["params"][4:7]
            p = _to_enu(lat, lon, rel + origin[2], origin)
            assert np.linalg.norm(pts - p, axis=1).min() < 1e-6
            if item["command"] == 22:  # take-off to the start
                continue
            if last is not None:
                clock += np.linalg.norm(p - last) / speed
            clock += item["params"][0] if item["command"] == 16 else 0.0
            last = p
        assert np.linalg.norm(last - pts[-1]) < 1e-6
        # the end of the flight: the last key time (the last waypoint holds nothing after it)
        assert clock == pytest.approx(keys["t"].iloc[-1], abs=1e-6)


def test_a_thinned_mission_keeps_every_key_point_within_the_tolerance_at_its_time(run, tmp_path):
    from solver.export.qgc import thin
    from solver.export.source import read_run

    plan = read_run(run[0])
    for keys in plan.keys:
        kept = thin(keys, 0.5)
        assert kept[0] == 0 and kept[-1] == len(keys.t) - 1 and len(kept) < len(keys.t)
        # the constant-velocity motion between kept points, at every key point's time
        for i, j in zip(kept[:-1], kept[1:]):
            for k in range(i + 1, j):
                frac = (keys.t[k] - keys.t[i]) / (keys.t[j] - keys.t[i])
                assert np.linalg.norm(keys.p[i] + frac * (keys.p[j] - keys.p[i]) - keys.p[k]) <= 0.5 + 1e-9


def test_the_review_page_and_the_report_link_the_exports_of_the_plan(sanity_shared, tmp_path):
    from solver.pipeline import Runner
    from tests.conftest import DATA, SHARED, copied_run

    out, _ = copied_run(sanity_shared, tmp_path / "run")
    assert main(["export", str(out), "--format", "crazyswarm"]) == 0
    sc = sanity_shared[0]
    report = Runner(sc, out, overrides=SHARED + ["report.pdf=off"], scenario_file=DATA / "sanity.yaml",
                    log=None).run()
    assert report.ran == ["report"]  # the export is the report's input: nothing else re-runs
    md = (out / "report" / "report.md").read_text()
    assert "[crazyswarm](../export/crazyswarm/index.csv)" in md
    assert (out / "report" / "../export/crazyswarm/index.csv").is_file()
    page = (out / "index.html").read_text()
    assert 'href="export/crazyswarm/index.csv"' in page
    # an export of another plan is not linked
    meta = out / "export" / "crazyswarm" / "export.json"
    data = json.loads(meta.read_text())
    meta.write_text(json.dumps({**data, "trajectory_hash": "0" * 64}))
    report = Runner(sc, out, overrides=SHARED + ["report.pdf=off"], scenario_file=DATA / "sanity.yaml",
                    log=None).run()
    assert report.ran == ["report"] and "export/crazyswarm" not in (out / "report" / "report.md").read_text()


def test_bad_runs_and_folders_get_one_line_and_nothing_written(run, tmp_path, capsys):
    out, _ = run
    # a folder of other files is not replaced
    other = tmp_path / "mine"
    other.mkdir()
    (other / "notes.txt").write_text("keep")
    assert main(["export", str(out), "--format", "setpoints", "--out", str(other)]) == 2
    assert "holds other files than an export" in capsys.readouterr().err
    assert [p.name for p in other.iterdir()] == ["notes.txt"]
    # a trajectory file edited since the run
    import shutil

    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("report", "animations", "figures"))
    poly = copy / "trajectory" / "polynomials.json"
    poly.write_text(poly.read_text().replace("1", "2", 1))
    assert main(["export", str(copy), "--format", "crazyswarm"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "differ from the ones its manifest recorded" in err
    assert not (copy / "export").exists()


# --- refitting into fewer pieces ------------------------------------------------------------------
def _own_eval(breaks, coeffs, t, r=0):
    """The r-th derivative of a piecewise polynomial in scaled time, evaluated here."""
    k = np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, len(breaks) - 2)
    T = breaks[k + 1] - breaks[k]
    tau = (t - breaks[k]) / T
    out = np.zeros((len(t), 3))
    for j in range(r, coeffs.shape[1]):
        out += coeffs[k, j, :] * (math.perm(j, r) * tau ** (j - r) / T**r)[:, None]
    return out


def test_a_refitted_flight_stays_within_its_tolerance_and_as_smooth(run):
    from solver.export.refit import refit
    from solver.export.source import read_run

    plan = read_run(run[0])
    for tr in plan.drones:
        new = refit(tr, 0.01)
        assert len(new.breaks) < len(tr.breaks) / 3
        assert new.breaks[0] == tr.breaks[0] and new.breaks[-1] == tr.breaks[-1]
        assert set(new.breaks) <= set(tr.breaks)
        t = np.linspace(tr.breaks[0], tr.breaks[-1], 20001)
        gap = np.linalg.norm(_own_eval(new.breaks, new.coeffs, t) - _own_eval(tr.breaks, tr.coeffs, t), axis=1)
        assert gap.max() <= 0.01 and gap.max() > 1e-6  # within the tolerance, and not the same
        # at every kept break the derivatives 1-3 agree from both sides, as the flight's do
        inner = new.breaks[1:-1]
        for r in (1, 2, 3):
            left = _own_eval(new.breaks, new.coeffs, inner - 1e-9, r)
            right = _own_eval(new.breaks, new.coeffs, inner + 1e-9, r)
            assert np.abs(left - right).max() < 1e-3 * 10**r


def test_refit_uploads_fit_memory_and_are_verified_again(run, tmp_path, monkeypatch):
    out, samples = run
    index, dest = _export(out, tmp_path, "--format", "crazyswarm", "--refit", "0.01")
    assert (index.groupby("drone").size() == 1).all() and (index["pieces"] <= 31).all()
    meta = json.loads((dest / "export.json").read_text())
    assert meta["refitted_flights"] == 3 and meta["kept_exact"] == []
    for drone, rows in samples.groupby("drone"):
        up = index[index["drone"] == drone].iloc[0]
        pieces = read_uav_trajectory(dest / up["file"])
        p = eval_uav(pieces, rows["t"].to_numpy() - up["start_s"])[:, :3]
        assert np.linalg.norm(p - rows[["x", "y", "z"]].to_numpy(), axis=1).max() <= 0.01
    # a refitted flight the verifier refuses goes back to its exact pieces
    from solver.export import refit as rf

    real = rf.verify_all

    def refuse_b(scenario, trajs, dt, near=0.0, memo=None):
        check = real(scenario, trajs, dt, near)
        from dataclasses import replace

        if any(t.drone == "B" and len(t.breaks) < 40 for t in trajs):
            return replace(check, violations=(("separation", "B", "A", 1.0, 0, 0, 0, 1.0, 10.0),))
        return check

    monkeypatch.setattr(rf, "verify_all", refuse_b)
    index, dest = _export(out, tmp_path / "again", "--format", "crazyswarm", "--refit", "0.01")
    meta = json.loads((dest / "export.json").read_text())
    assert meta["kept_exact"] == ["A", "B"] and meta["refitted_flights"] == 1
    assert (index.groupby("drone").size()[["A", "B"]] > 1).all() and (index.groupby("drone").size()["C"] == 1)


def test_a_mission_from_and_to_the_ground_takes_off_holds_and_lands():
    from solver.export.qgc import mission
    from solver.export.source import KeyPoints

    origin = (22.5, 113.9, 5.0)
    # rest at the start until 4 s, a leg, a hover of 3 s at the goal on the ground
    keys = KeyPoints(np.array([4.0, 9.0, 14.0, 17.0]),
                     np.array([[0, 0, 0], [50, 0, 10], [100, 0, 0], [100, 0, 0]], dtype=float))
    items = mission(keys, origin, 0.0, "G")["mission"]["items"]
    commands = [i["command"] for i in items]
    assert commands[0] == 22 and commands[-1] == 21 and commands.count(16) == 3
    assert items[0]["params"][6] == pytest.approx(1.0, abs=1e-6)  # 1 m up, not to the ground
    start, over_goal = items[1], items[-2]
    assert start["command"] == 16 and start["params"][0] == 4.0
    assert over_goal["command"] == 16 and over_goal["params"][0] == pytest.approx(3.0)
    assert over_goal["params"][6] == pytest.approx(1.0, abs=1e-3)
    assert all(i["command"] != 16 or i["params"][6] >= 1.0 - 1e-3 for i in items)
    json.dumps(items, allow_nan=False)  # strict JSON


def test_a_timetable_that_goes_back_or_jumps_is_refused(run, tmp_path, capsys):
    import shutil

    out, _ = run
    copy = tmp_path / "copy"
    shutil.copytree(out, copy, ignore=shutil.ignore_patterns("report", "animations", "figures"))
    table = copy / "trajectory" / "timetable.csv"
    frame = pd.read_csv(table, dtype={"drone": str})
    frame.loc[3, "t"] = frame.loc[2, "t"]  # two places at one time
    frame.to_csv(table, index=False)
    from solver.files import sha256_file
    from solver.pipeline.manifest import read_manifest

    manifest = read_manifest(copy / "trajectory")
    manifest["outputs"]["timetable.csv"] = sha256_file(table)  # as if the stage had written it
    (copy / "trajectory" / "manifest.json").write_text(json.dumps(manifest))
    assert main(["export", str(copy), "--format", "qgc", "--origin", "1,2,3"]) == 2
    assert "go back, or jump between places" in capsys.readouterr().err
    # an export folder of another format is not replaced
    assert main(["export", str(out), "--format", "setpoints", "--out", str(tmp_path / "e")]) == 0
    assert main(["export", str(out), "--format", "crazyswarm", "--out", str(tmp_path / "e")]) == 2
    assert "an export of another format (setpoints)" in capsys.readouterr().err
