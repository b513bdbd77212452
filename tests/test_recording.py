"""Tests of quadmj.recording: Episode -> .rrd -> Episode, the 3D scene and the blueprint."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pyarrow as pa
import pytest
from rerun.chunk import RrdReader

from quadmj.episode import Episode
from quadmj.recording import (
    APPLICATION_ID,
    read_recording,
    read_recording_meta,
    recording_id_for,
    write_recording,
)

# A free body with a box, an arm capsule, four rotor cylinders and sites r1..r4, plus a rotated
# child body (a camera box) whose fixed transform must be composed; a floor on the world body.
MJCF = """
<mujoco model="tiny_quad">
  <worldbody>
    <geom name="floor" type="plane" size="5 5 0.1"/>
    <geom name="pillar" type="box" pos="2 2 0.5" size="0.1 0.1 0.5"/>
    <body name="quad" pos="0.3 -0.2 1" quat="0.9238795 0 0 0.3826834">
      <freejoint/>
      <geom name="frame" type="box" size="0.1 0.08 0.02" rgba="0.2 0.2 0.2 1" mass="1"/>
      <geom name="arm" type="capsule" fromto="-0.1 0 0 0.1 0 0" size="0.01" mass="0"/>
      <geom name="prop1" type="cylinder" pos="0.12 -0.12 0.03" size="0.05 0.005" mass="0"/>
      <geom name="prop2" type="cylinder" pos="-0.12 -0.12 0.03" size="0.05 0.005" mass="0"/>
      <geom name="prop3" type="cylinder" pos="-0.12 0.12 0.03" size="0.05 0.005" mass="0"/>
      <geom name="prop4" type="cylinder" pos="0.12 0.12 0.03" size="0.05 0.005" mass="0"/>
      <geom name="hidden_collision" type="box" size="0.2 0.2 0.05" group="3" mass="0"/>
      <site name="r1" pos="0.12 -0.12 0.03"/>
      <site name="r2" pos="-0.12 -0.12 0.03"/>
      <site name="r3" pos="-0.12 0.12 0.03"/>
      <site name="r4" pos="0.12 0.12 0.03"/>
      <body name="gimbal" pos="0.05 0 -0.04" quat="0.7071068 0 0.7071068 0">
        <geom name="camera" type="box" pos="0.01 0.02 0" size="0.01 0.02 0.03" mass="0.01"/>
        <geom name="lens" type="sphere" pos="0 0 0.03" size="0.008" mass="0"/>
      </body>
    </body>
  </worldbody>
</mujoco>
"""

VEHICLE_GEOMS = {"frame", "arm", "prop1", "prop2", "prop3", "prop4", "camera", "lens"}

SHAPES: dict[str, tuple[int, ...]] = {
    "truth/position": (3,),
    "truth/velocity": (3,),
    "truth/quaternion": (4,),
    "truth/euler": (3,),
    "truth/angular_velocity": (3,),
    "reference/position": (3,),
    "reference/velocity": (3,),
    "reference/yaw": (),
    "error/position": (3,),
    "measurement/quaternion": (4,),
    "rotor/command": (4,),
    "rotor/force": (4,),
    "rotor/speed": (4,),
    "rotor/saturated": (),
    "disturbance/force": (3,),
    "disturbance/torque": (3,),
    "controller/v": (3,),
    "controller/attitude_desired": (3,),
    "controller/attitude_commanded": (3,),
    "controller/attitude_error": (3,),
    "controller/V_p": (),
    "controller/V_att": (),
    "controller/saturated": (),
    "controller/guard": (),
    "controller/gain_matrix": (2, 2),
}


def make_meta() -> dict:
    return {
        "scenario": {
            "name": "hover_yaw",
            "seed": 7,
            "duration": 2.0,
            "controller": {"name": "hierarchical_blf", "gains": {"kp": [160.0, 160.0, 160.0]}},
            "disturbance": None,
        },
        "seed": 7,
        "controller": "hierarchical_blf",
        "dt": 0.001,
        "passed": True,
        "metrics": {"rmse_position": 0.0123, "max_tilt": [0.1, 0.2], "ok": True, "nan": None},
        "versions": {"quadmj": "0.1.0", "git_commit": "abc123", "mujoco": "4.0.1", "rerun": "0.41"},
        "termination": {"reason": "complete", "t": 2.0, "step": 2000},
        "barrier_widths": {"roll": 0.9, "pitch": 0.9},
        "rotor_speed_limits": [100.0, 1200.0],
    }


def make_episode(n: int = 2000, seed: int = 0, meta: dict | None = None) -> Episode:
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 1e-3
    series = {k: rng.standard_normal((n, *s)) for k, s in SHAPES.items()}
    q = rng.standard_normal((n, 4))
    series["truth/quaternion"] = q / np.linalg.norm(q, axis=1, keepdims=True)
    series["rotor/force"] = np.abs(series["rotor/force"]) + 1.0
    series["rotor/saturated"] = (rng.random(n) < 0.2).astype(np.float64)
    if n >= 4:  # values that a lossy path would not preserve bit for bit
        series["controller/V_p"][:4] = [np.nan, np.inf, -0.0, 5e-324]
    return Episode(name="hover_yaw", t=t, series=series, meta=make_meta() if meta is None else meta)


@pytest.fixture(scope="module")
def model() -> mujoco.MjModel:
    return mujoco.MjModel.from_xml_string(MJCF)


@pytest.fixture(scope="module")
def written(tmp_path_factory: pytest.TempPathFactory, model: mujoco.MjModel):
    episode = make_episode()
    path = tmp_path_factory.mktemp("rec") / "runs" / "hover_yaw.rrd"
    write_recording(path, episode, model)
    return path, episode


def chunks_by_entity(path: Path) -> dict[str, list]:
    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        out.setdefault(chunk.entity_path.lstrip("/"), []).append(chunk)
    return out


def static_batch(path: Path, entity: str):
    chunks = [c for c in chunks_by_entity(path)[entity] if c.is_static]
    assert len(chunks) == 1
    return chunks[0].to_record_batch()


def blueprint_components(path: Path) -> list[tuple[str, str, list]]:
    """The components of the file's last blueprint (the refined one sent at close)."""
    reader = RrdReader(path)
    store = reader.blueprints()[-1]
    out = []
    for chunk in reader.stream(store=store):
        batch = chunk.to_record_batch()
        for field in batch.schema.names:
            if field.startswith(("ViewBlueprint:", "ViewContents:", "ContainerBlueprint:")):
                out.append((chunk.entity_path, field, batch.column(field).to_pylist()[0]))
    return out


def bits(a: np.ndarray) -> np.ndarray:
    return np.ascontiguousarray(a, dtype=np.float64).view(np.uint64)


# --- round trip -----------------------------------------------------------------------------------


def test_series_round_trip_bit_exact(written):
    path, episode = written
    back = read_recording(path)
    assert back.name == episode.name
    assert list(back.series) == list(episode.series)
    for key, arr in episode.series.items():
        got = back.series[key]
        assert got.dtype == np.float64, key
        assert got.shape == arr.shape, key
        assert np.array_equal(bits(got), bits(arr)), key


def test_time_round_trip_within_a_nanosecond(written):
    path, episode = written
    back = read_recording(path)
    assert back.t.dtype == np.float64
    assert back.t.shape == episode.t.shape
    # rounded to the nearest ns: at most 0.5 ns (truncation, rr.TimeColumn's own, gives ~1 ns)
    assert np.max(np.abs(back.t - episode.t)) < 0.6e-9


def test_irregular_and_long_times_round_trip(tmp_path, model):
    rng = np.random.default_rng(3)
    t = 86_400.0 + np.cumsum(rng.uniform(1e-4, 2e-3, 500))  # a day in, irregular steps
    episode = Episode("irregular", t, {"truth/position": rng.standard_normal((500, 3))}, {})
    write_recording(tmp_path / "irregular.rrd", episode, model)
    back = read_recording(tmp_path / "irregular.rrd")
    assert np.max(np.abs(back.t - t)) < 0.6e-9


def test_meta_round_trip_keeps_types(written):
    path, episode = written
    meta = read_recording(path).meta
    assert meta == episode.meta
    assert type(meta["seed"]) is int
    assert type(meta["dt"]) is float
    assert type(meta["passed"]) is bool
    assert type(meta["termination"]["t"]) is float  # 2.0 stays a float
    assert type(meta["termination"]["step"]) is int
    assert read_recording_meta(path) == episode.meta


def test_meta_field_types_may_change_between_recordings(tmp_path, model):
    # Regression: rr.AnyValues caches the Arrow type of a field name process-wide; without
    # explicit Arrow arrays, value=0.5 after value=7 was silently dropped from the file.
    metas = [{"x": 7, "y": {"a": 1}}, {"x": 0.5, "y": {"a": "text"}}, {"x": "s", "y": {"a": True}}]
    for i, meta in enumerate(metas):
        path = tmp_path / f"m{i}.rrd"
        write_recording(path, make_episode(10, meta=meta), model)
        assert read_recording(path).meta == meta


def test_numpy_values_in_meta_become_plain_python(tmp_path, model):
    meta = {"gain": np.float64(1.5), "count": np.int64(3), "vec": np.array([1.0, 2.0]), "t": (1, 2)}
    write_recording(tmp_path / "np.rrd", make_episode(10, meta=meta), model)
    assert read_recording(tmp_path / "np.rrd").meta == {
        "gain": 1.5,
        "count": 3,
        "vec": [1.0, 2.0],
        "t": [1, 2],
    }


def test_scenario_and_metrics_stored_as_json_properties(written):
    path, episode = written
    batch = static_batch(path, "__properties/scenario")
    assert json.loads(batch.column("json").to_pylist()[0][0]) == episode.meta["scenario"]
    batch = static_batch(path, "__properties/versions")
    assert batch.column("git_commit").to_pylist()[0] == ["abc123"]


def test_recording_id_is_deterministic(written):
    path, _ = written
    (store,) = RrdReader(path).recordings()
    assert store.application_id == APPLICATION_ID
    assert store.recording_id == recording_id_for("hover_yaw", 7)
    assert recording_id_for("hover_yaw", 7) != recording_id_for("hover_yaw", 8)


# --- early stops and edge cases -------------------------------------------------------------------


def test_single_row_episode_is_readable(tmp_path, model):
    episode = make_episode(1)
    write_recording(tmp_path / "one.rrd", episode, model)
    back = read_recording(tmp_path / "one.rrd")
    assert len(back) == 1
    for key, arr in episode.series.items():
        assert back.series[key].shape == arr.shape
        assert np.array_equal(bits(back.series[key]), bits(arr))
    assert back.meta == episode.meta


def test_empty_episode_writes_metadata_only(tmp_path, model):
    episode = make_episode(0)
    write_recording(tmp_path / "empty.rrd", episode, model)
    back = read_recording(tmp_path / "empty.rrd")
    assert len(back) == 0
    assert back.meta == episode.meta
    assert {k: v.shape for k, v in back.series.items()} == {
        k: v.shape for k, v in episode.series.items()
    }
    entities = {f"/{e}" for e in chunks_by_entity(tmp_path / "empty.rrd")}
    queries = {
        q
        for _, f, v in blueprint_components(tmp_path / "empty.rrd")
        if f == "ViewContents:query"
        for q in v
    }
    assert {q for q in queries if "*" not in q and "$" not in q} <= entities


def test_without_model_draws_no_geoms(tmp_path):
    write_recording(tmp_path / "nomodel.rrd", make_episode(50))
    entities = set(chunks_by_entity(tmp_path / "nomodel.rrd"))
    assert {"world", "world/quadrotor", "world/path/actual"} <= entities
    assert not entities & {f"world/quadrotor/{g}" for g in VEHICLE_GEOMS}


def test_overwrite_is_atomic_and_leaves_no_partial_file(tmp_path, model):
    path = tmp_path / "over.rrd"
    write_recording(path, make_episode(10, seed=1), model)
    episode = make_episode(20, seed=2)
    write_recording(path, episode, model)
    assert len(read_recording(path)) == 20
    assert sorted(p.name for p in tmp_path.iterdir()) == ["over.rrd"]


@pytest.mark.parametrize(
    ("key", "value", "match"),
    [
        ("world/thing", np.zeros(5), "reserved"),
        ("derived/x", np.zeros(5), "reserved"),
        ("truth/short", np.zeros(4), "expected 5 rows"),
        ("truth/text", np.array(["a"] * 5), "non-numeric"),
    ],
)
def test_bad_series_are_rejected(tmp_path, key, value, match):
    episode = Episode("bad", np.arange(5) * 1e-3, {key: value}, {})
    with pytest.raises(ValueError, match=match):
        write_recording(tmp_path / "bad.rrd", episode)
    assert not list(tmp_path.iterdir())


def test_disabled_rerun_is_an_error_not_a_missing_file(tmp_path, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    with pytest.raises(RuntimeError, match="RERUN"):
        write_recording(tmp_path / "off.rrd", make_episode(5))


def test_read_errors(tmp_path):
    with pytest.raises(FileNotFoundError):
        read_recording(tmp_path / "nope.rrd")
    junk = tmp_path / "junk.rrd"
    junk.write_bytes(b"not an rrd file at all")
    with pytest.raises(ValueError, match=r"junk\.rrd"):
        read_recording(junk)


def test_write_of_40k_rows_and_40_series_reads_back(tmp_path, model):
    # A realistic size (40 s at 1 kHz, 40 series): every row comes back. How fast the write is,
    # is measured by benchmarks/perf.py (part f), not asserted here.
    n = 40_000
    episode = make_episode(n)
    rng = np.random.default_rng(1)
    for i in range(40 - len(episode.series)):
        episode.series[f"controller/extra{i}"] = rng.standard_normal((n, 3))
    write_recording(tmp_path / "big.rrd", episode, model)
    back = read_recording(tmp_path / "big.rrd")
    assert len(back) == n
    assert np.array_equal(back["controller/extra0"], episode["controller/extra0"])


# --- 3D scene -------------------------------------------------------------------------------------


def test_expected_entities_present(written):
    path, episode = written
    entities = set(chunks_by_entity(path))
    expected = {
        "world",
        "world/quadrotor",
        "world/quadrotor/axes",
        "world/quadrotor/thrust",
        "world/path/actual",
        "world/path/desired",
        "derived/position/x",
        "derived/filter/y",
        "derived/attitude/yaw",
        "derived/rotor_speed_limits",
        "markers",
        *(f"world/quadrotor/{g}" for g in VEHICLE_GEOMS),
        *episode.series,
    }
    assert expected <= entities
    # world geoms, planes and hidden (group 3) collision geoms are not drawn
    assert not entities & {
        "world/quadrotor/floor",
        "world/quadrotor/pillar",
        "world/quadrotor/hidden_collision",
    }


def test_world_is_z_up(written):
    path, _ = written
    batch = static_batch(path, "world")
    assert "ViewCoordinates:xyz" in batch.schema.names


def _body_frame_geoms(model: mujoco.MjModel) -> mujoco.MjData:
    """MuJoCo's own geom poses with the vehicle body at the world origin, unrotated."""
    data = mujoco.MjData(model)
    data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
    mujoco.mj_forward(model, data)
    return data


def _xyzw_to_mat(q) -> np.ndarray:
    x, y, z, w = np.asarray(q, dtype=np.float64) / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
            [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
            [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)],
        ]
    )


@pytest.mark.parametrize(
    ("geom", "archetype", "center_field"),
    [
        ("frame", "Boxes3D", "centers"),
        ("prop3", "Cylinders3D", "centers"),
        ("camera", "Boxes3D", "centers"),  # on the rotated child body
        ("lens", "Ellipsoids3D", "centers"),
    ],
)
def test_geoms_are_in_the_body_frame(written, model, geom, archetype, center_field):
    path, _ = written
    data = _body_frame_geoms(model)
    g = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, geom)
    batch = static_batch(path, f"world/quadrotor/{geom}")
    center = batch.column(f"{archetype}:{center_field}").to_pylist()[0][0]
    np.testing.assert_allclose(center, data.geom_xpos[g], atol=1e-6)
    quat = batch.column(f"{archetype}:quaternions").to_pylist()[0][0]
    np.testing.assert_allclose(_xyzw_to_mat(quat), data.geom_xmat[g].reshape(3, 3), atol=1e-6)


def test_box_and_cylinder_sizes(written, model):
    path, _ = written
    half = static_batch(path, "world/quadrotor/frame").column("Boxes3D:half_sizes")
    np.testing.assert_allclose(half.to_pylist()[0][0], [0.1, 0.08, 0.02], rtol=1e-6)
    cyl = static_batch(path, "world/quadrotor/prop1")
    assert cyl.column("Cylinders3D:lengths").to_pylist()[0][0] == pytest.approx(0.01)
    assert cyl.column("Cylinders3D:radii").to_pylist()[0][0] == pytest.approx(0.05)


def test_capsule_starts_at_one_end(written, model):
    # Rerun capsules run from `translations` along +z; MuJoCo's are centred on the geom.
    path, _ = written
    batch = static_batch(path, "world/quadrotor/arm")
    start = np.array(batch.column("Capsules3D:translations").to_pylist()[0][0])
    quat = batch.column("Capsules3D:quaternions").to_pylist()[0][0]
    length = batch.column("Capsules3D:lengths").to_pylist()[0][0]
    end = start + _xyzw_to_mat(quat) @ [0, 0, length]
    ends = sorted([start.tolist(), end.tolist()])
    np.testing.assert_allclose(ends, [[-0.1, 0, 0], [0.1, 0, 0]], atol=1e-6)


def _temporal(path: Path, entity: str):
    """The temporal rows of an entity, over all its chunks, sorted by time (the writer streams:
    an entity spans several chunks)."""
    chunks = [c for c in chunks_by_entity(path)[entity] if not c.is_static]
    tables = [pa.Table.from_batches([c.to_record_batch()]) for c in chunks]
    table = pa.concat_tables(tables, promote_options="default")
    return table.sort_by("sim_time")


def test_body_pose_follows_truth_decimated(written):
    path, episode = written
    batch = _temporal(path, "world/quadrotor")
    ns = batch.column("sim_time").cast("int64").to_numpy()
    idx = np.rint(ns / 1e6).astype(int)  # dt = 1 ms
    assert idx[0] == 0 and idx[-1] == len(episode) - 1
    assert np.all(np.diff(idx) <= 10)  # about 100 Hz
    translation = np.array([r[0] for r in batch.column("Transform3D:translation").to_pylist()])
    np.testing.assert_allclose(translation, episode["truth/position"][idx], rtol=1e-6, atol=1e-6)
    quat = np.array([r[0] for r in batch.column("Transform3D:quaternion").to_pylist()])
    wxyz = episode["truth/quaternion"][idx]
    np.testing.assert_allclose(quat, wxyz[:, [1, 2, 3, 0]], atol=1e-6)  # MuJoCo wxyz -> xyzw


def test_thrust_arrows_at_rotor_sites_scaled_by_force(written, model):
    path, episode = written
    static = static_batch(path, "world/quadrotor/thrust")
    origins = np.array(static.column("Arrows3D:origins").to_pylist()[0])
    data = _body_frame_geoms(model)
    sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, f"r{i}") for i in range(1, 5)]
    np.testing.assert_allclose(origins, data.site_xpos[sites], atol=1e-6)

    batch = _temporal(path, "world/quadrotor/thrust")
    vectors = batch.column("Arrows3D:vectors").to_pylist()
    assert all(len(row) == 4 for row in vectors)
    v = np.array(vectors)  # (M, 4, 3)
    np.testing.assert_allclose(v[..., :2], 0, atol=1e-7)  # along body z
    ns = batch.column("sim_time").cast("int64").to_numpy()
    force = episode["rotor/force"][np.rint(ns / 1e6).astype(int)]
    ratio = v[..., 2] / force
    np.testing.assert_allclose(ratio, ratio[0, 0], rtol=1e-5)


def test_paths_are_line_strips(written):
    path, episode = written
    strip = static_batch(path, "world/path/desired").column("LineStrips3D:strips").to_pylist()[0]
    points = np.array(strip[0])
    np.testing.assert_allclose(points[0], episode["reference/position"][0], rtol=1e-6)
    np.testing.assert_allclose(points[-1], episode["reference/position"][-1], rtol=1e-6)
    assert 100 <= len(points) <= 300  # decimated from 2000


def _derived(path: Path, entity: str) -> np.ndarray:
    chunks = [c for c in chunks_by_entity(path)[entity] if not c.is_static]
    return np.concatenate(
        [np.array(c.to_record_batch().column("Scalars:scalars").to_pylist()) for c in chunks]
    )


def test_derived_series(written):
    path, episode = written
    de = episode["truth/velocity"] - episode["reference/velocity"]
    for i, axis in enumerate("xyz"):
        filt = _derived(path, f"derived/filter/{axis}")
        np.testing.assert_array_equal(
            filt, np.column_stack([episode["controller/v"][:, i], de[:, i]])
        )
        pos = _derived(path, f"derived/position/{axis}")
        np.testing.assert_array_equal(pos[:, 0], episode["truth/position"][:, i])
        np.testing.assert_array_equal(pos[:, 1], episode["reference/position"][:, i])
    for i, angle in enumerate(("roll", "pitch", "yaw")):
        att = _derived(path, f"derived/attitude/{angle}")  # actual, commanded, desired
        np.testing.assert_array_equal(att[:, 0], episode["truth/euler"][:, i])
        np.testing.assert_array_equal(att[:, 1], episode["controller/attitude_commanded"][:, i])
        np.testing.assert_array_equal(att[:, 2], episode["controller/attitude_desired"][:, i])
    limits = _derived(path, "derived/rotor_speed_limits")
    assert limits.tolist() == [[100.0, 1200.0], [100.0, 1200.0]]
    # derived/ entities are not episode series
    assert not any(k.startswith("derived/") for k in read_recording(path).series)


def test_series_lines_name_components(written):
    path, _ = written
    names = static_batch(path, "truth/euler").column("SeriesLines:names").to_pylist()[0]
    assert names == ["roll (truth) [rad]", "pitch (truth) [rad]", "yaw (truth) [rad]"]
    names = static_batch(path, "rotor/speed").column("SeriesLines:names").to_pylist()[0]
    assert names == [f"r{i} (speed) [rad/s]" for i in range(1, 5)]
    names = static_batch(path, "disturbance/torque").column("SeriesLines:names").to_pylist()[0]
    assert names[0] == "x (torque) [N m]"
    names = static_batch(path, "truth/quaternion").column("SeriesLines:names").to_pylist()[0]
    assert [n.split()[0] for n in names] == ["w", "x", "y", "z"]


# --- blueprint ------------------------------------------------------------------------------------


def test_blueprint_is_saved_with_the_paper_views(written):
    path, _ = written
    reader = RrdReader(path)
    # the layout saved at open (no data yet) and the same layout refined at close
    stores = reader.blueprints()
    assert len(stores) == 2
    assert {s.application_id for s in stores} == {APPLICATION_ID}
    components = blueprint_components(path)
    names = {v[0] for _, f, v in components if f == "ViewBlueprint:display_name"}
    for fragment in (
        "x vs x_d [m] (fig. 3)",
        "Position error e [m] (fig. 4)",
        "filter v vs true velocity error [m/s]",
        "roll [rad] (fig. 7)",
        "Attitude error [rad] (fig. 8)",
        "Rotor speeds with limits [rad/s]",
        "Rotor thrust",
        "Lyapunov",
        "Disturbance torque [N m]",
    ):
        assert any(fragment in n for n in names), fragment
    containers = {v[0] for _, f, v in components if f == "ContainerBlueprint:display_name"}
    assert {"Position", "Filter", "Attitude", "Rotors", "Limits", "Lyapunov", "Disturb."} <= (
        containers
    )
    assert "Estimator" not in containers  # no estimator series in this episode
    kinds = [v[0] for _, f, v in components if f == "ViewBlueprint:class_identifier"]
    assert kinds.count("3D") == 1
    queries = {q for _, f, v in components if f == "ViewContents:query" for q in v}
    assert {"/derived/filter/x", "/derived/rotor_speed_limits", "/error/position"} <= queries
    assert "/markers" in {v[0] for _, f, v in components if f == "ViewBlueprint:space_origin"}


def test_blueprint_only_references_existing_entities(tmp_path, model):
    # A baseline: no barrier, no filter output, no Lyapunov functions.
    episode = make_episode(100)
    for key in [k for k in episode.series if k.startswith("controller/")]:
        del episode.series[key]
    del episode.meta["barrier_widths"]
    path = tmp_path / "baseline.rrd"
    write_recording(path, episode, model)
    entities = {f"/{e}" for e in chunks_by_entity(path)}
    components = blueprint_components(path)
    queries = {q for _, f, v in components if f == "ViewContents:query" for q in v}
    plain = {q for q in queries if "*" not in q and "$" not in q}
    assert plain <= entities
    assert not any(q.startswith("/derived/filter") for q in queries)
    names = {v[0] for _, f, v in components if f == "ViewBlueprint:display_name"}
    assert not any("Lyapunov" in n or "arrier" in n for n in names)


def test_a_failed_rerun_write_becomes_an_os_error(tmp_path, monkeypatch):
    # rerun reports a dead file writer as a bare RuntimeError; quadmj reports it as an I/O error
    # (exit 3, one line), ENOSPC when the file system is (nearly) full.
    import errno
    import shutil
    from collections import namedtuple

    from quadmj.recording.writer import _write_error

    usage = namedtuple("usage", "total used free")
    exc = RuntimeError("File-writer thread shut down prematurely")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 10**9 - 4096, 4096))
    err = _write_error(tmp_path / "a.rrd", exc)
    assert err.errno == errno.ENOSPC and err.filename == str(tmp_path / "a.rrd")
    monkeypatch.setattr(shutil, "disk_usage", lambda p: usage(10**9, 0, 10**9))
    assert _write_error(tmp_path / "a.rrd", exc).errno == errno.EIO


@pytest.mark.parametrize("rows, width", [(1, 1), (1, 4), (7, 3), (4096, 2), (13, 1)])
def test_scalar_column_is_the_array_rerun_builds(rows, width):
    # The writer builds the Scalars column itself (zero-copy values, cached offsets); it must be
    # the very array rr.Scalars.columns(...).partition(...) gives: type, offsets, bits, no nulls.
    import rerun as rr

    from quadmj.recording._format import scalar_column

    rng = np.random.default_rng(rows * 10 + width)
    buffer = rng.standard_normal((rows, width + 5))
    values = buffer[:, 2 : 2 + width]  # a column slice of a row buffer: not contiguous
    values[0, 0] = np.nan
    if rows > 2:
        values[rows // 2, width - 1] = np.inf
        values[rows - 1, 0] = -0.0
    column = scalar_column(values)
    (reference,) = rr.Scalars.columns(scalars=values.reshape(-1)).partition(np.full(rows, width))
    ours, theirs = column.as_arrow_array(), reference.as_arrow_array()
    assert column.component_descriptor() == reference.component_descriptor()
    assert ours.type == theirs.type and len(ours) == len(theirs) == rows
    assert ours.offsets.equals(theirs.offsets)
    assert ours.null_count == theirs.null_count == 0
    assert ours.values.null_count == theirs.values.null_count == 0
    bits = ours.values.to_numpy().view(np.uint64)
    np.testing.assert_array_equal(bits, theirs.values.to_numpy().view(np.uint64))
    np.testing.assert_array_equal(bits, np.ascontiguousarray(values).reshape(-1).view(np.uint64))


def test_partial_and_nan_chunks_round_trip_bit_exact(tmp_path):
    # Chunks of 1 row, a partial last chunk and non-finite values through the streaming writer.
    from quadmj.recording.writer import RecordingWriter

    n = 10
    t = np.arange(n) * 1e-3
    rng = np.random.default_rng(3)
    series = {"a/vec": rng.standard_normal((n, 3)), "a/scalar": rng.standard_normal(n)}
    series["a/vec"][4] = [np.nan, np.inf, -np.inf]
    series["a/scalar"][7] = np.nan
    path = tmp_path / "chunks.rrd"
    writer = RecordingWriter(path, "chunks", {"seed": 1}, {"a/vec": (3,), "a/scalar": ()})
    for start, stop in [(0, 1), (1, 2), (2, 9), (9, 10)]:
        writer.write(start, t[start:stop], {k: v[start:stop] for k, v in series.items()})
    writer.close({"seed": 1})
    back = read_recording(path)
    for key, value in series.items():
        np.testing.assert_array_equal(back.series[key].view(np.uint64), value.view(np.uint64))


def test_each_write_goes_to_rerun_in_one_send_chunks_call(tmp_path, model, monkeypatch):
    # the rows of a write (series, helper plots, 3D scene) are one batch of chunks: one wake-up
    # of rerun's batcher instead of one per entity; the file holds the same data
    import rerun as rr

    calls: list[list[str]] = []
    original = rr.RecordingStream.send_chunks

    def spy(self, chunks):
        chunks = list(chunks)
        calls.append([c.entity_path for c in chunks])
        return original(self, chunks)

    monkeypatch.setattr(rr.RecordingStream, "send_chunks", spy)
    episode = make_episode(2500)
    path = tmp_path / "batched.rrd"
    write_recording(path, episode, model)  # chunks of CHUNK_ROWS = 4096: one write
    assert len(calls) == 1
    sent = set(calls[0])
    assert {f"/{k}" for k in episode.series} <= sent
    assert {"/world/quadrotor", "/world/quadrotor/thrust", "/derived/position/x"} <= sent
    back = read_recording(path)
    for key, value in episode.series.items():
        np.testing.assert_array_equal(bits(back.series[key]), bits(value))


def test_an_empty_chunk_batch_sends_nothing():
    from quadmj.recording._format import ChunkBatch

    class Rec:
        def send_chunks(self, chunks):
            raise AssertionError("nothing to send")

    ChunkBatch(Rec()).send()  # type: ignore[arg-type]


@pytest.mark.parametrize("batch_rows", [1, 7, 16, 1000])
def test_gathered_rows_round_trip_bit_exact(tmp_path, model, monkeypatch, batch_rows):
    # the streaming writer gathers the series' rows up to BATCH_ROWS before sending them: writes
    # straddling the batch, larger than it, a one-row write and the close's partial batch
    import rerun as rr

    import quadmj.recording.writer as writer_module
    from quadmj.recording.writer import RecordingWriter

    monkeypatch.setattr(writer_module, "BATCH_ROWS", batch_rows)
    sends: list[int] = []
    original = rr.RecordingStream.send_chunks

    def spy(self, chunks):
        chunks = list(chunks)
        sends.append(len(chunks))
        return original(self, chunks)

    monkeypatch.setattr(rr.RecordingStream, "send_chunks", spy)
    episode = make_episode(60)
    episode.series["truth/velocity"][13] = [np.nan, np.inf, -0.0]
    shapes = {k: v.shape[1:] for k, v in episode.series.items()}
    path = tmp_path / f"gathered{batch_rows}.rrd"
    writer = RecordingWriter(path, "gathered", episode.meta, shapes, model)
    for start, stop in [(0, 5), (5, 6), (6, 30), (30, 41), (41, 60)]:
        part = {k: v[start:stop] for k, v in episode.series.items()}
        writer.write(start, episode.t[start:stop], part)
    writer.close(episode.meta)
    assert sum(sends) > 0 and len(sends) <= 5
    back = read_recording(path)
    np.testing.assert_allclose(back.t, episode.t, atol=1e-9)
    for key, value in episode.series.items():
        np.testing.assert_array_equal(bits(back.series[key]), bits(value))
    chunks = chunks_by_entity(path)
    # writes of 5, 1, 24, 11 and 19 rows: a write that does not fit sends the gathered rows first
    expected = {1: 5, 7: 4, 16: 4, 1000: 1}[batch_rows]
    assert len([c for c in chunks["truth/position"] if not c.is_static]) == expected
