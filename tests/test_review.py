"""The review layer of a recording: markers, helper plots fed in chunks, and the blueprint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import rerun.blueprint as rrb
from rerun.chunk import RrdReader

from quadmj.episode import Episode
from quadmj.recording import read_recording, write_recording
from quadmj.recording.blueprint import TAB_TITLES, build_blueprint, camera, shapes_of
from quadmj.recording.events import reference_bounds, scenario_events, transient_window
from quadmj.recording.review import MARKERS_ENTITY, ReviewWriter
from quadmj.recording.style import _component_names
from quadmj.recording.views import ViewSample

DT = 1e-3


def paper_meta(duration: float = 40.0, **extra) -> dict:
    return {
        "scenario": {
            "name": "demo",
            "duration": duration,
            "reference": {"type": "paper", "origin": [0.0, 0.0, 3.0]},
            "initial": {"position": [0.0, 0.0, 3.0]},
            "disturbances": {
                "force": [{"type": "step", "value": [1.0, 0.0, 0.0], "time": 5.0, "end": 8.0}],
                "torque": [
                    {"type": "gust", "amplitude": [0, 0, 0.05], "frequency": 1, "start": 12}
                ],
            },
        },
        "barrier_widths": {"roll": 0.9, "pitch": 0.9},
        "rotor_speed_limits": [0.0, 1000.0],
        "hover_force_n": 2.0,
        "termination": {"reason": "completed", "message": "completed the scenario"},
        **extra,
    }


def demo_episode(n: int = 40_000, meta: dict | None = None) -> Episode:
    t = np.arange(n) * DT
    rng = np.random.default_rng(1)
    sat = np.zeros(n)
    sat[100:250] = 1.0  # first interval 0.100-0.249 s
    sat[3000:3010] = 1.0
    margin = np.ones((n, 2))
    margin[1234, 1] = 0.42  # the minimum: pitch at 1.234 s
    err = 1e-4 * rng.standard_normal((n, 3))
    err[777, 1] = -0.0127  # the peak: y at 0.777 s
    speed = np.full((n, 4), 400.0) + rng.standard_normal((n, 4))
    k = 1.25e-5
    series = {
        "truth/position": rng.standard_normal((n, 3)),
        "reference/position": rng.standard_normal((n, 3)),
        "error/position": err,
        "rotor/speed": speed,
        "rotor/force": k * speed**2,
        "rotor/saturated": sat,
        "controller/barrier_margin": margin,
        "controller/guard": np.zeros(n),
    }
    return Episode("demo", t, series, paper_meta() if meta is None else meta)


def markers_in(path: Path) -> list[tuple[float, str, str]]:
    rows = []
    for chunk in RrdReader(path).stream():
        if chunk.entity_path.lstrip("/") != MARKERS_ENTITY or chunk.is_static:
            continue
        b = chunk.to_record_batch()
        ns = b.column("sim_time").cast("int64").to_pylist()
        texts = b.column("TextLog:text").to_pylist()
        levels = b.column("TextLog:level").to_pylist()
        rows += [(s / 1e9, t[0], lv[0]) for s, t, lv in zip(ns, texts, levels, strict=True)]
    return sorted(rows)


def test_markers_are_in_the_file_at_their_instants(tmp_path):
    episode = demo_episode()
    path = tmp_path / "demo.rrd"
    write_recording(path, episode)
    rows = markers_in(path)
    at = {text: (t, level) for t, text, level in rows}

    def find(fragment: str) -> tuple[float, str]:
        hits = [v for k, v in at.items() if fragment in k]
        assert len(hits) == 1, (fragment, list(at))
        return hits[0]

    assert find("reference: paper starts") == (0.0, "INFO")
    assert find("yaw step to 0.7854 rad")[0] == pytest.approx(20.0)
    assert find("yaw step to 0 rad")[0] == pytest.approx(30.0)
    assert find("disturbance force: step [1, 0, 0] N")[0] == pytest.approx(5.0)
    assert find("disturbance force: step ends")[0] == pytest.approx(8.0)
    assert find("disturbance torque: gust")[0] == pytest.approx(12.0)
    t, level = find("rotors saturate (first of 2 intervals, 0.16 s in all)")
    assert (t, level) == (pytest.approx(0.1), "WARN")
    assert find("rotors leave saturation")[0] == pytest.approx(0.25)
    assert find("barrier margin minimum 0.420 (pitch)")[0] == pytest.approx(1.234)
    assert find("peak position error y=-0.0127 m")[0] == pytest.approx(0.777)
    assert not any("early stop" in k for k in at)
    assert not any("guard" in k for k in at)  # it never acted
    # the markers are not episode series, and the series are untouched
    back = read_recording(path)
    assert MARKERS_ENTITY not in back.series
    for key, arr in episode.series.items():
        np.testing.assert_array_equal(back[key], arr)


def test_early_stop_is_marked_at_the_last_row(tmp_path):
    meta = paper_meta()
    meta["termination"] = {"reason": "fly_away", "message": "left the 50 m box"}
    episode = demo_episode(2500, meta)
    path = tmp_path / "stop.rrd"
    write_recording(path, episode)
    rows = markers_in(path)
    stop = [r for r in rows if "early stop" in r[1]]
    assert stop == [(pytest.approx(2.499), "early stop (fly_away): left the 50 m box", "ERROR")]
    # events after the stop (yaw steps at 20 s and 30 s) are not marked
    assert not any("yaw step" in r[1] for r in rows)


def test_chunked_review_gives_the_same_markers_as_one_call():
    episode = demo_episode(6000)
    shapes = shapes_of(episode.series)
    whole = ReviewWriter("demo", shapes, episode.meta)
    chunked = ReviewWriter("demo", shapes, episode.meta)

    class Sink:  # no recording needed to compare the events
        def send_columns(self, *args, **kwargs):
            pass

    sink = Sink()
    whole.add(sink, 0, episode.t, episode.series)  # type: ignore[arg-type]
    for start in range(0, 6000, 97):  # chunk edges inside the saturation intervals
        stop = min(start + 97, 6000)
        part = {k: v[start:stop] for k, v in episode.series.items()}
        chunked.add(sink, start, episode.t[start:stop], part)  # type: ignore[arg-type]
    assert chunked.events() == whole.events()
    assert sum("saturate" in e.text for e in whole.events()) == 1


def test_scenario_events_and_windows():
    meta = paper_meta()
    kinds = [(e.t, e.kind) for e in scenario_events(meta)]
    assert (20.0, "yaw_step") in kinds and (5.0, "disturbance") in kinds
    assert transient_window(meta) == (0.0, 3.0)
    assert transient_window(meta, "yaw") == (19.5, 22.5)
    assert transient_window(paper_meta(duration=2.0)) is None  # no shorter than the run
    assert scenario_events({}) == [] and transient_window({}) == (0.0, 3.0)


def test_camera_frames_the_reference_path_and_the_start():
    meta = paper_meta()
    lo, hi = reference_bounds(meta)
    np.testing.assert_allclose(lo, [0.0, 0.0, 3.0 - (1 - np.exp(-4.0))], atol=1e-9)
    np.testing.assert_allclose(hi, [0.0, 0.0, 3.0])
    eye = camera(meta)
    assert eye is not None
    assert camera({}) is None


def _titles(bp: rrb.Blueprint) -> list[str]:
    (tabs,) = [c for c in bp.root_container.contents if isinstance(c, rrb.Tabs)]
    return [str(c.name) for c in tabs.contents]


def test_tabs_are_short_and_the_estimator_tab_appears_with_its_series():
    base = {
        "truth/position": (3,),
        "reference/position": (3,),
        "error/position": (3,),
        "truth/euler": (3,),
        "rotor/speed": (4,),
        "rotor/force": (4,),
    }
    titles = _titles(build_blueprint("demo", base, paper_meta()))
    assert "Estimator" not in titles
    assert all(len(t) <= 10 for t in titles) and set(titles) <= set(TAB_TITLES)
    est = base | {
        "estimator/euler": (3,),
        "estimator/gyro_bias": (3,),
        "estimator/innovation": (3,),
        "error/attitude_estimate": (3,),
        "error/tilt_estimate": (),
        "error/gyro_bias_estimate": (3,),
    }
    titles = _titles(build_blueprint("demo", est, paper_meta(), active_tab=2))
    assert titles[-1] == "Estimator"
    with pytest.raises(ValueError, match="active_tab"):
        build_blueprint("demo", est, paper_meta(), active_tab=len(titles))


def test_a_synthetic_estimator_episode_is_written_with_its_tab(tmp_path):
    n = 500
    rng = np.random.default_rng(3)
    series = {
        "truth/position": rng.standard_normal((n, 3)),
        "estimator/euler": rng.standard_normal((n, 3)),
        "estimator/gyro_bias": rng.standard_normal((n, 3)),
        "error/attitude_estimate": rng.standard_normal((n, 3)),
        "error/tilt_estimate": rng.standard_normal(n),
    }
    path = tmp_path / "est.rrd"
    write_recording(path, Episode("est", np.arange(n) * DT, series, paper_meta(0.5)))
    store = RrdReader(path).blueprints()[-1]
    names = set()
    for chunk in RrdReader(path).stream(store=store):
        b = chunk.to_record_batch()
        for field in ("ContainerBlueprint:display_name", "ViewBlueprint:display_name"):
            if field in b.schema.names:
                names |= {v[0] for v in b.column(field).to_pylist() if v}
    assert "Estimator" in names
    assert "Attitude estimate error [rad]" in names
    assert "Tilt estimate error [rad]" in names
    back = read_recording(path)
    for key, arr in series.items():
        np.testing.assert_array_equal(back[key], arr)


def test_series_names_carry_units():
    assert _component_names("error/attitude_estimate", 3)[0] == "roll (error) [rad]"
    assert _component_names("estimator/gyro_bias", 3)[2] == "r (estimator) [rad/s]"
    assert _component_names("controller/v", 3)[0] == "x (v) [m/s]"
    assert _component_names("rotor/saturated", 1) == ["rotor/saturated (0/1)"]
    assert _component_names("controller/V_p", 1) == ["V_p"]


def test_view_data_is_bounded_and_keeps_the_exact_extent():
    from quadmj.recording.views import VIEW_DATA_ROWS, view_data

    n = 50_001
    t = np.arange(n) * DT
    y = np.zeros(n)
    y[12_345] = 7.0  # a one-row peak the sample may skip; the extent must not
    data = view_data("demo", t, {"error/position": np.column_stack([y, y, y])}, {})
    assert data is not None
    assert data.t.size <= VIEW_DATA_ROWS
    assert data.extent["error/position"] == (0.0, 7.0)
    np.testing.assert_allclose(np.diff(data.t), 16 * DT)  # every 16th row: 50001 / 16 <= 4000
    assert data.t[0] == 0.0


def test_view_data_sample_does_not_depend_on_the_chunking():
    # the writer feeds the sample in chunks of any length (the streamed run's 4096 rows, the
    # decimated run's fewer, a last partial chunk): same rows and extents as in one go
    rng = np.random.default_rng(5)
    n = 9_001
    t = np.arange(n) * DT
    series = {"error/position": rng.standard_normal((n, 3)), "reference/yaw": rng.random(n)}
    series["error/position"][100, 1] = np.nan
    series["error/position"][8_000, 2] = np.inf
    series["reference/yaw"][:50] = np.nan
    whole = ViewSample()
    whole.add(t, series, {})
    chunked = ViewSample()
    for start in range(0, n, 997):
        part = {k: v[start : start + 997] for k, v in series.items()}
        chunked.add(t[start : start + 997], part, {})
    a, b = whole.data(), chunked.data()
    assert a is not None and b is not None
    np.testing.assert_array_equal(a.t, b.t)
    np.testing.assert_array_equal(a.t, t[:: whole.stride])
    for key in series:
        np.testing.assert_array_equal(a.values[key], b.values[key])
    finite = series["error/position"][np.isfinite(series["error/position"])]
    assert a.extent == b.extent
    assert a.extent["error/position"] == (finite.min(), finite.max())


def test_finite_extent_skips_nan_and_infinities():
    from quadmj.recording.views import _finite_extent

    assert _finite_extent(np.array([[1.0, -2.0], [3.0, 0.5]])) == (-2.0, 3.0)
    assert _finite_extent(np.array([1.0, np.nan, -4.0])) == (-4.0, 1.0)
    assert _finite_extent(np.array([np.inf, 2.0, -np.inf])) == (2.0, 2.0)
    assert _finite_extent(np.array([np.nan, np.inf])) is None
    assert _finite_extent(np.zeros((0, 3))) is None


def test_legend_goes_where_it_hides_no_data():
    from quadmj.recording.blueprint import legend_corner
    from quadmj.recording.views import view_data

    t = np.arange(40_000) * DT
    step = np.where((t >= 20) & (t < 30), 0.785, 0.0)  # the paper's yaw step and its return
    data = view_data("demo", t, {"reference/yaw": step}, {})
    # top right holds the plateau before the return at 30 s, bottom right the zero after it
    assert legend_corner(data, ["reference/yaw"], None, rows=4) == rrb.Corner2D.LeftTop
    assert legend_corner(None, ["reference/yaw"], None) == rrb.Corner2D.RightTop


def test_flat_series_get_a_minimum_span():
    from quadmj.recording.views import MIN_SPAN, narrow_ranges, view_data

    n = 3000
    t = np.arange(n) * DT
    noise = 1e-17 * np.random.default_rng(0).standard_normal((n, 3))
    data = view_data("demo", t, {"error/position": noise, "rotor/speed": np.ones((n, 4))}, {})
    ranges = narrow_ranges(data)
    lo, hi = ranges["error/position"]
    assert hi - lo == pytest.approx(MIN_SPAN["m"]) and lo < 0 < hi
    assert ranges["rotor/speed"] == pytest.approx((1 - 0.01, 1 + 0.01))
    moving = view_data("demo", t, {"error/position": np.linspace(0, 1, n)[:, None]}, {})
    assert narrow_ranges(moving) == {}


def test_shared_view_properties_are_what_rerun_builds_from_the_plain_arguments():
    # build_blueprint shares one converted VisibleTimeRanges / PlotLegend / ScalarAxis between
    # views; a view gets the same components as from rerun's own conversion of the arguments
    from quadmj.recording.blueprint import _legend, _time_ranges, _window, _y_axis

    def props(view: rrb.TimeSeriesView) -> dict[str, list]:
        out = {}
        for name, arch in view.properties.items():
            for batch in arch.as_component_batches():
                key = f"{name}/{batch.component_descriptor().component}"
                out[key] = batch.as_arrow_array().to_pylist()
        return out

    plain = rrb.TimeSeriesView(
        contents=["/a"],
        time_ranges=[_window(0.0, 3.0)],
        axis_y=rrb.ScalarAxis(range=(-1.0, 2.0)),
        plot_legend=rrb.PlotLegend(corner=rrb.Corner2D.LeftBottom, visible=False),
    )
    shared = rrb.TimeSeriesView(
        contents=["/a"],
        time_ranges=_time_ranges(0.0, 3.0),
        axis_y=_y_axis(-1.0, 2.0),
        plot_legend=_legend(rrb.Corner2D.LeftBottom, False),
    )
    assert props(shared) == props(plain) and len(props(plain)) >= 4
    assert _time_ranges(0.0, 3.0) is _time_ranges(0.0, 3.0)


SCENARIO_FILES = sorted((Path(__file__).resolve().parent.parent / "scenarios").glob("*.yaml"))


@pytest.mark.parametrize("path", SCENARIO_FILES, ids=lambda p: p.stem)
def test_recording_context_from_the_scenario_equals_the_one_read_from_its_meta(path):
    # A run builds its recording's description from the typed Scenario; write_recording of an
    # episode reads it from meta["scenario"] (Scenario.to_dict). Same run, same description.
    from quadmj.recording.context import RecordingContext
    from quadmj.scenario import load_scenario

    sc = load_scenario(path)
    meta = {
        "scenario": sc.to_dict(),
        "seed": sc.seed,
        "hover_force_n": 4.9,
        "rotor_speed_limits": [0.0, 1200.0],
    }
    typed = RecordingContext.from_scenario(sc, meta)
    assert typed == RecordingContext.from_meta(meta)
    assert typed.duration == sc.duration
    assert typed.rotor_speed_limits == (0.0, 1200.0)
    assert list(typed.events) == scenario_events(meta)
    assert typed.reference_bounds == reference_bounds(meta)
    for kind in ("start", "yaw"):
        assert typed.transient_window(kind) == transient_window(meta, kind)


def test_recording_context_of_a_foreign_meta_is_empty_not_an_error():
    from quadmj.recording.context import RecordingContext

    ctx = RecordingContext.from_meta({"scenario": {"reference": {"type": "nonsense"}}})
    assert ctx == RecordingContext()
    assert ctx.transient_window("yaw") == (0.0, 3.0)
    limits = RecordingContext.from_meta({"rotor_speed_limits": [0.0, float("inf")]})
    assert limits.rotor_speed_limits is None


def _eye_distance(eye) -> float:
    pos = np.asarray(eye.position.as_arrow_array().to_pylist()[0])
    target = np.asarray(eye.look_target.as_arrow_array().to_pylist()[0])
    return float(np.linalg.norm(pos - target))


def test_camera_padding_follows_the_vehicle_size():
    hover = {
        "scenario": {
            "name": "h",
            "duration": 5.0,
            "reference": {"type": "hover", "origin": [0.0, 0.0, 1.0]},
            "initial": {"position": [0.0, 0.0, 1.0]},
        }
    }
    small = _eye_distance(camera({**hover, "vehicle_extent_m": 0.075}))
    large = _eye_distance(camera({**hover, "vehicle_extent_m": 0.46}))
    unknown = _eye_distance(camera(hover))  # an older recording: the paper's 0.35 m padding
    # a hover's box is a point padded on every side: half-diagonal sqrt(3) pad, pad = the size
    assert small / large == pytest.approx(0.075 / 0.46, rel=1e-6)  # rerun keeps float32
    assert small == pytest.approx(2.2 * np.sqrt(3) * 0.075, rel=1e-6)
    assert unknown == pytest.approx(2.2 * np.sqrt(3) * 0.35, rel=1e-6)
    # a path much larger than the vehicle: the padding adds one extent on every side
    path = {**hover, "scenario": {**hover["scenario"], "initial": {"position": [4.0, 0, 1.0]}}}
    d = _eye_distance(camera({**path, "vehicle_extent_m": 0.1}))
    half = 0.5 * np.linalg.norm([4.0 + 0.2, 0.2, 0.2])
    assert d == pytest.approx(2.2 * half, rel=1e-6)


def test_vehicle_extent_is_the_farthest_geom_reach(tmp_path):
    import mujoco

    from quadmj.plant import vehicle_extent

    xml = tmp_path / "v.xml"
    xml.write_text(
        "<mujoco><worldbody><body name='quadrotor' pos='0 0 1'><freejoint/>"
        "<site name='imu'/><geom type='sphere' size='0.05' pos='0.3 0 0' mass='1'/>"
        "<body pos='0 -0.1 0'><geom type='sphere' size='0.02' pos='0 -0.1 0' mass='0.1'/></body>"
        "</body><geom type='plane' size='5 5 0.1'/></worldbody></mujoco>"
    )
    model = mujoco.MjModel.from_xml_path(str(xml))
    assert vehicle_extent(model) == pytest.approx(0.35, rel=1e-12)  # the floor does not count
