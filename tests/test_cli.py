"""The command line under fault injection: exit codes, one-line errors, pre-flight, batches."""

from __future__ import annotations

import errno
import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from quadmj import _cli, run
from quadmj.controllers import registry
from quadmj.controllers.hierarchical_blf import HierarchicalBLF

REPO = Path(__file__).resolve().parent.parent
SCENARIOS = REPO / "scenarios"
SHORT = ("--set", "duration=0.05", "--no-progress")


class ExplodingController(HierarchicalBLF):
    """Raises inside update() on its third tick: a bug in a third-party controller."""

    name = "exploding"
    ticks = 0

    def update(self, meas, ref):
        ExplodingController.ticks += 1
        if ExplodingController.ticks == 3:
            raise ZeroDivisionError("the controller divided by zero")
        return super().update(meas, ref)


class ExitingController(HierarchicalBLF):
    """Calls sys.exit(0) inside update(): must not end the command silently with 0."""

    name = "exiting"

    def update(self, meas, ref):
        raise SystemExit(0)


def test_system_exit_inside_a_controller_is_an_internal_error(capsys, tmp_path, monkeypatch):
    monkeypatch.setitem(registry._runtime, "exiting", ExitingController)
    args = [SCENARIOS / "hover_yaw.yaml", "--set", "controller.name=exiting", *SHORT]
    code, err, _ = cli(capsys, *args, "--out", tmp_path)
    assert code == 3
    assert len(err) == 1 and err[0].startswith(
        "error: hover_yaw.yaml: internal error: SystemExit(0) raised inside the run (at tests/"
    ), err


def test_an_unknown_key_from_set_names_set(capsys, tmp_path, no_physics):
    code, err, _ = cli(
        capsys, SCENARIOS / "hover_yaw.yaml", "--set", "nope.key=1", "--out", tmp_path
    )
    assert code == 2 and err[0].startswith("error: --set: nope: unknown key; valid keys: "), err


def test_compare_calls_deep_json_bad_input(capsys, tmp_path):
    from quadmj import compare

    deep = tmp_path / "deep.json"
    deep.write_text('{"x":' * 100_000 + "1" + "}" * 100_000)
    assert compare.main([str(deep), str(deep)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"quadmj.compare: error: {deep}: not valid JSON for quadmj: nested too deeply"]


@pytest.fixture
def exploding(monkeypatch: pytest.MonkeyPatch) -> str:
    monkeypatch.setitem(registry._runtime, "exploding", ExplodingController)
    monkeypatch.setattr(ExplodingController, "ticks", 0)
    return "exploding"


@pytest.fixture
def no_physics(monkeypatch: pytest.MonkeyPatch) -> None:
    """Fails the test if any simulation starts."""

    def refuse(*args, **kwargs):
        raise AssertionError("a simulation started although a pre-flight check should fail")

    monkeypatch.setattr("quadmj.simulate.run", refuse)


def cli(capsys: pytest.CaptureFixture[str], *args: object) -> tuple[int, list[str], str]:
    """Runs the main in-process: exit code, stderr lines, stdout."""
    code = run.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.err.strip().splitlines(), captured.out


def scenario_dir(tmp_path: Path, *names: str) -> Path:
    d = tmp_path / "batch"
    d.mkdir(exist_ok=True)
    for name in names:
        shutil.copy(SCENARIOS / f"{name}.yaml", d / f"{name}.yaml")
    return d


# --------------------------------------------------------------------------------------------
# Exit code 3: environment and internal failures
# --------------------------------------------------------------------------------------------


def test_an_exception_in_a_controller_exits_3_with_one_line(capsys, tmp_path, exploding):
    args = [SCENARIOS / "hover_yaw.yaml", "--set", f"controller.name={exploding}", *SHORT]
    code, err, _ = cli(capsys, *args, "--out", tmp_path)
    assert code == _cli.EXIT_INTERNAL
    assert len(err) == 1, err
    assert err[0].startswith(
        "error: hover_yaw.yaml: internal error: ZeroDivisionError: the controller divided by zero"
        " (at tests/test_cli.py:"
    ), err
    assert "--debug" in err[0]
    assert not list(tmp_path.iterdir())  # nothing written for a run that crashed


def test_debug_shows_the_traceback(capsys, tmp_path, exploding, monkeypatch):
    args = [SCENARIOS / "hover_yaw.yaml", "--set", f"controller.name={exploding}", *SHORT]
    code, err, _ = cli(capsys, *args, "--out", tmp_path, "--debug")
    assert code == 3
    assert err[0] == "Traceback (most recent call last):"
    assert err[-1].startswith("error: hover_yaw.yaml: internal error: ZeroDivisionError")
    monkeypatch.setenv("QUADMJ_DEBUG", "1")
    ExplodingController.ticks = 0
    code, err, _ = cli(capsys, *args, "--out", tmp_path)
    assert code == 3 and err[0] == "Traceback (most recent call last):"


@pytest.mark.parametrize(
    ("exc", "code", "line"),
    [
        (KeyboardInterrupt(), 130, "interrupted"),
        (MemoryError(), 3, "error: hover_yaw.yaml: out of memory (MemoryError)"),
        (RecursionError("maximum recursion depth exceeded"), 3, "error: hover_yaw.yaml: internal"),
        (
            ModuleNotFoundError("No module named 'rerun'", name="rerun"),
            3,
            "error: hover_yaw.yaml: ",
        ),
    ],
)
def test_no_traceback_without_debug(capsys, tmp_path, monkeypatch, exc, code, line):
    def boom(*args, **kwargs):
        raise exc

    monkeypatch.setattr("quadmj.simulate.run", boom)
    got, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", *SHORT, "--out", tmp_path)
    assert got == code
    assert len(err) == 1 and err[0].startswith(line), err
    assert "Traceback" not in "\n".join(err)


def test_a_failed_write_exits_3_and_the_batch_goes_on(capsys, tmp_path, monkeypatch):
    from quadmj.recording.writer import RecordingWriter

    batch = scenario_dir(tmp_path, "hover_yaw", "step_x")
    out = tmp_path / "out"
    real = RecordingWriter.write

    def write(self, start, t, series):  # the .rrd is streamed: the disk fills during the run
        if self.name == "hover_yaw":
            raise OSError(errno.ENOSPC, "No space left on device", str(out / "hover_yaw.rrd"))
        return real(self, start, t, series)

    monkeypatch.setattr(RecordingWriter, "write", write)
    code, err, stdout = cli(capsys, batch, *SHORT, "--out", out)
    assert code == 3
    assert err == [
        f"error: hover_yaw.yaml: writing to --out {out}: I/O error: {out}/hover_yaw.rrd: "
        "No space left on device"
    ]
    assert (out / "step_x.metrics.json").exists() and (out / "step_x.rrd").exists()
    assert not (out / "hover_yaw.rrd").exists() and not (out / "hover_yaw.metrics.json").exists()
    assert not list(out.glob(".*.tmp"))  # no temporaries left behind
    assert "1 of 2 scenarios ran; not run: hover_yaw.yaml (3)" in stdout


# --------------------------------------------------------------------------------------------
# Exit code 2: found before any physics
# --------------------------------------------------------------------------------------------


def test_an_impossible_out_is_found_before_any_physics(capsys, tmp_path, no_physics):
    blocker = tmp_path / "file"
    blocker.write_text("")
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", blocker / "runs")
    assert code == 2
    assert err == [
        f"error: --out: {blocker}/runs: cannot create it: a parent is a file, not a directory"
    ]
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", blocker)
    assert err == [f"error: --out: {blocker}: exists and is not a directory"]


def test_a_non_writable_out_is_found_before_any_physics(capsys, tmp_path, no_physics):
    if os.geteuid() == 0:
        pytest.skip("root writes everywhere")
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o500)
    try:
        code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", out)
    finally:
        out.chmod(0o700)
    assert code == 2
    assert err == [f"error: --out: {out}: not writable: Permission denied"]


def test_rerun_off_is_found_before_any_physics(capsys, tmp_path, no_physics, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", tmp_path)
    assert code == 2
    assert err == [
        "error: RERUN: expected Rerun logging enabled to write the .rrd recordings, got "
        "RERUN='off'; unset it, or pass --no-record"
    ]


def test_rerun_off_with_no_record_runs(capsys, tmp_path, monkeypatch):
    monkeypatch.setenv("RERUN", "off")
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", *SHORT, "--no-record")
    assert code in (0, 1) and err == []


def test_a_name_too_long_for_the_file_system(capsys, tmp_path, no_physics):
    code, err, _ = cli(
        capsys, SCENARIOS / "hover_yaw.yaml", "--set", "name=" + "n" * 250, "--out", tmp_path
    )
    assert code == 2 and len(err) == 1
    assert err[0].startswith(
        "error: --set: name: expected a name whose output files fit the file system's 255-byte "
        "limit (NAME_MAX), got 250 bytes: "
    ), err


def test_an_obstacle_where_an_output_goes(capsys, tmp_path, no_physics):
    out = tmp_path / "out"
    for obstacle in (".hover_yaw.lock", "hover_yaw.rrd", "hover_yaw.metrics.json"):
        (out / obstacle).mkdir(parents=True)
        code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", out)
        assert code == 2
        assert err == [
            f"error: --out: {out / obstacle}: expected a file (or nothing) there, got a "
            "directory; remove it"
        ]
        (out / obstacle).rmdir()


def test_a_dangling_or_looping_out_symlink(capsys, tmp_path, no_physics):
    (tmp_path / "dangling").symlink_to(tmp_path / "nowhere")
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", tmp_path / "dangling")
    assert code == 2
    assert err == [f"error: --out: {tmp_path}/dangling: dangling symlink to {tmp_path}/nowhere"]
    (tmp_path / "l1").symlink_to(tmp_path / "l2")
    (tmp_path / "l2").symlink_to(tmp_path / "l1")
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", tmp_path / "l1")
    assert (code, err) == (2, [f"error: --out: {tmp_path}/l1: symlink loop"])


def test_a_recording_that_cannot_fit_on_disk(capsys, tmp_path, no_physics, monkeypatch):
    code, err, _ = cli(
        capsys, SCENARIOS / "hover_yaw.yaml", "--set", "duration=1e9", "--out", tmp_path
    )
    assert code == 2 and len(err) == 1
    assert err[0].startswith(
        "error: --set: duration: expected a recording that fits on disk, got 1e+09 s = "
    ), err
    # the same check against a nearly full disk, with the scenario's own duration
    from quadmj import preflight

    usage = type("Usage", (), {"total": 1 << 30, "used": (1 << 30) - (1 << 20), "free": 1 << 20})
    monkeypatch.setattr(preflight.shutil, "disk_usage", lambda path: usage)
    code, err, _ = cli(capsys, SCENARIOS / "hover_yaw.yaml", "--out", tmp_path)
    assert code == 2 and len(err) == 1
    assert err[0].startswith("error: hover_yaw.yaml: duration: expected a recording that fits ")
    assert err[0].endswith(
        "with 1.05 MB free in " + str(tmp_path) + "; shorten the run, record "
        "at a lower rate or pass --no-record"
    ), err


def test_an_episode_that_cannot_fit_in_memory_for_the_python_api(monkeypatch):
    from quadmj.errors import ConfigError
    from quadmj.scenario import load_scenario
    from quadmj.simulate import run as simulate

    monkeypatch.setattr("quadmj.simulate.build", lambda *a, **k: pytest.fail("built a run"))
    scenario = load_scenario(SCENARIOS / "hover_yaw.yaml", ["duration=1e9"])
    with pytest.raises(ConfigError) as info:
        simulate(scenario)
    assert str(info.value).startswith(
        "hover_yaw.yaml: duration: expected a run whose episode fits in memory, got 1e+09 s = "
    )


MALFORMED_MODELS = {
    "unclosed.xml": ("<mujoco><worldbody>\n", "got malformed XML: no element found: line 2"),
    "noextension": ("<mujoco><worldbody>\n", "got malformed XML"),
    "notmjcf.xml": ("<robot name='x'/>\n", "with a <mujoco> root element, got <robot>"),
    "empty_world.xml": ("<mujoco/>\n", "not a quadmj quadrotor model: "),
    "bad_value.xml": (
        "<mujoco><worldbody><geom type='nope' size='1'/></worldbody></mujoco>\n",
        "not a quadmj quadrotor model: not a valid MJCF model: XML Error: invalid keyword",
    ),
}


@pytest.mark.parametrize("name", sorted(MALFORMED_MODELS))
def test_a_malformed_model_is_bad_input_and_leaves_no_mujoco_log(
    capsys, tmp_path, monkeypatch, no_physics, name
):
    text, needle = MALFORMED_MODELS[name]
    model = tmp_path / name
    model.write_text(text)
    monkeypatch.chdir(tmp_path)
    code, err, _ = cli(
        capsys,
        SCENARIOS / "hover_yaw.yaml",
        "--set",
        f"plant.model={model}",
        "--out",
        tmp_path / "out",
    )
    assert code == 2 and len(err) == 1, err
    assert err[0].startswith(f"error: --set: plant.model: {model}: ")
    assert needle in err[0], err
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_the_dm_control_environment_leaves_no_mujoco_log(tmp_path, monkeypatch):
    from quadmj.env import make_env
    from quadmj.plant import ModelError

    model = tmp_path / "noextension"
    model.write_text("<mujoco><worldbody>\n")
    monkeypatch.chdir(tmp_path)
    with pytest.raises(ModelError, match="not a valid MJCF model"):
        make_env(SCENARIOS / "hover_yaw.yaml", [f"plant.model={model}"])
    assert not (tmp_path / "MUJOCO_LOG.TXT").exists()


def test_set_errors_found_while_building_name_set(capsys, tmp_path):
    code, err, _ = cli(
        capsys,
        SCENARIOS / "roll_0p2.yaml",
        "--set",
        "initial.attitude=[1.2, 0, 0]",
        "--out",
        tmp_path,
    )
    assert code == 2
    assert err[0].startswith("error: --set: initial: initial roll error"), err
    code, err, _ = cli(
        capsys,
        SCENARIOS / "hover_yaw.yaml",
        "--set",
        "plant.inertia_scale=[1, 1, 9]",
        "--out",
        tmp_path,
    )
    assert code == 2
    # (the line is the vehicle file's, assets/quadrotor.xml, since the vehicle is attached)
    assert len(err) == 1 and err[0].startswith(
        "error: --set: plant: the overridden model does not compile: Error: inertia must satisfy "
        "A + B >= C; use 'balanceinertia' to fix Element name 'quadrotor', id 1, line "
    ), err
    # the same problem written in the file names the file
    bad = tmp_path / "bad.yaml"
    text = (SCENARIOS / "roll_0p2.yaml").read_text()
    assert "  attitude: [0.2, 0.0, 0.0]\n" in text
    bad.write_text(text.replace("  attitude: [0.2, 0.0, 0.0]", "  attitude: [1.2, 0.0, 0.0]"))
    code, err, _ = cli(capsys, bad, "--out", tmp_path)
    assert code == 2 and err[0].startswith("error: bad.yaml: initial: initial roll error"), err


# --------------------------------------------------------------------------------------------
# Odd scenario files, in subprocesses with a timeout (a hang must fail, not block the suite)
# --------------------------------------------------------------------------------------------


def run_cli(tmp_path: Path, *args: object, timeout: float = 120) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "quadmj.run", *map(str, args)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        timeout=timeout,
        check=False,
    )


def test_a_fifo_in_directory_mode_neither_hangs_nor_stops_the_batch(tmp_path):
    batch = scenario_dir(tmp_path, "hover_yaw")
    os.mkfifo(batch / "pipe.yaml")
    proc = run_cli(tmp_path, batch, *SHORT, "--out", tmp_path / "out", timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.splitlines() == [
        "error: pipe.yaml: is a FIFO (named pipe), not a regular file"
    ]
    assert (tmp_path / "out" / "hover_yaw.metrics.json").exists()
    assert "Traceback" not in proc.stderr


def test_a_symlink_loop_and_a_directory(tmp_path):
    (tmp_path / "a.yaml").symlink_to(tmp_path / "b.yaml")
    (tmp_path / "b.yaml").symlink_to(tmp_path / "a.yaml")
    proc = run_cli(tmp_path, tmp_path / "a.yaml", "--out", tmp_path / "out", timeout=60)
    assert proc.returncode == 2
    assert proc.stderr.splitlines() == [
        "error: a.yaml: symlink loop (too many levels of symbolic links)"
    ]


# --------------------------------------------------------------------------------------------
# Directory mode
# --------------------------------------------------------------------------------------------


def test_two_scenarios_with_one_name_refuse_the_batch(capsys, tmp_path, no_physics):
    batch = scenario_dir(tmp_path, "hover_yaw", "step_x")
    text = (batch / "step_x.yaml").read_text()
    assert text.startswith("name: step_x\n")
    (batch / "step_x.yaml").write_text(text.replace("name: step_x", "name: hover_yaw", 1))
    code, err, _ = cli(capsys, batch, "--out", tmp_path / "out")
    assert code == 2
    assert err == [
        "error: hover_yaw.yaml, step_x.yaml: name: expected unique scenario names in a batch, got "
        "'hover_yaw' 2 times (each run writes hover_yaw.rrd and hover_yaw.metrics.json)"
    ]
    assert not (tmp_path / "out").exists()


def test_a_bad_scenario_does_not_stop_the_batch(capsys, tmp_path):
    batch = scenario_dir(tmp_path, "hover_yaw")
    (batch / "broken.yaml").write_text("duration: [\n")
    code, err, stdout = cli(capsys, batch, *SHORT, "--out", tmp_path / "out")
    assert code == 2
    assert len(err) == 1 and err[0].startswith("error: broken.yaml: line "), err
    assert (tmp_path / "out" / "hover_yaw.rrd").exists()
    doc = json.loads((tmp_path / "out" / "hover_yaw.metrics.json").read_text())
    assert doc["scenario"] == "hover_yaw"
    assert "1 of 2 scenarios ran; not run: broken.yaml (2)" in stdout


# --------------------------------------------------------------------------------------------
# The other commands follow the same convention
# --------------------------------------------------------------------------------------------


def test_compare_and_bench_exit_3_on_an_internal_failure(capsys, tmp_path, monkeypatch):
    from quadmj import bench, compare

    doc = {"scenario": {"name": "x"}, "metrics": {"m": 1.0}, "passed": True}
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "x.metrics.json").write_text(json.dumps(doc))

    def broken(*args, **kwargs):
        raise RuntimeError("compare bug")

    monkeypatch.setattr(compare, "compare_runs", broken)
    code = compare.main([str(tmp_path / "a"), str(tmp_path / "a")])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3
    assert len(err) == 1 and err[0].startswith(
        "quadmj.compare: error: internal error: RuntimeError: compare bug"
    )

    monkeypatch.setattr("quadmj.experiments.cli.run_matrix", broken)  # where bench.main finds it
    code = bench.main(
        ["--scenarios", str(SCENARIOS / "hover_yaw.yaml"), "--out", str(tmp_path / "b")]
    )
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3
    assert len(err) == 1 and err[0].startswith("quadmj.bench: error: internal error: RuntimeError")


def test_set_values_from_a_non_utf8_locale():
    """Under LC_ALL=C Python keeps argv's UTF-8 bytes as lone surrogates (surrogateescape)."""
    from quadmj.errors import ConfigError
    from quadmj.scenario import load_scenario

    as_c_locale = "name=ünï".encode().decode("ascii", "surrogateescape")
    assert load_scenario(SCENARIOS / "hover_yaw.yaml", [as_c_locale]).name == "ünï"
    with pytest.raises(ConfigError, match=r"^--set: malformed override .*: expected UTF-8 text$"):
        load_scenario(SCENARIOS / "hover_yaw.yaml", ["name=\udcff"])


def test_a_closed_stderr_is_no_internal_error(tmp_path, monkeypatch):
    # Started with 2>&- (sys.stderr is None): the run and a sweep go on without a progress bar.
    monkeypatch.setattr(sys, "stderr", None)
    code = run.main(["hover_yaw", "--set", "duration=0.2", "--out", str(tmp_path / "r")])
    assert code in (0, 1)  # scored, not an internal error (3)
    sweep_file = tmp_path / "s.yaml"
    sweep_file.write_text(
        "name: s\nscenarios: [hover_yaw]\nset: [duration=0.2]\n"
        "axes:\n  plant.mass_scale: [1.0]\nseeds: 1\n"
    )
    from quadmj.sweep import main as sweep_main

    assert sweep_main([str(sweep_file), "--out", str(tmp_path / "sw"), "--jobs", "1"]) in (0, 1)


def test_sigterm_before_any_run_handler_is_one_line_and_143(capsys):
    """From the start of a command (its imports take ~0.8 s before the run loop's handlers are
    installed) SIGTERM ends it with one line and 143, not silently; the disposition is restored."""
    import signal
    import time

    reached: list[str] = []

    @_cli.command("quadmj-test")
    def main(argv=None) -> int:
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(5)  # the handler raises here, at once
        reached.append("after the sleep")
        return 0

    previous = signal.signal(signal.SIGTERM, signal.SIG_DFL)
    try:
        t0 = time.monotonic()
        assert main([]) == 143
        assert time.monotonic() - t0 < 4 and not reached
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_DFL
        err = capsys.readouterr().err.strip().splitlines()
        assert err == ["quadmj-test: interrupted by SIGTERM"]
        # a handler already in place (an embedding application's) is left alone
        seen: list[int] = []
        signal.signal(signal.SIGTERM, lambda s, f: seen.append(s))

        @_cli.command("quadmj-test")
        def polite(argv=None) -> int:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.05)
            return 0

        assert polite([]) == 0 and seen == [signal.SIGTERM]
    finally:
        signal.signal(signal.SIGTERM, previous)
