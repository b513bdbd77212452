"""Pre-flight checks: everything about a run that can be known wrong before any physics.

The command line runs these after loading the scenarios and before simulating any of them, so
that a run never spends minutes simulating only to find that it cannot write its results:

* :func:`check_output_dir`: ``--out`` can be created and written (a temporary file is created
  and removed there).
* :func:`check_recording_enabled`: the ``RERUN`` environment variable does not disable the
  recorder (``RERUN=off`` would fail every write after the physics).
* :func:`check_output_names`: ``<name>.metrics.json``, ``<name>.rrd``, their temporaries and lock
  are valid file names on that file system (no ``/`` or NUL, at most ``NAME_MAX`` bytes), and no
  directory stands where a final file goes.
* :func:`check_model`: ``plant.model`` (and ``plant.vehicle``) is a regular, well-formed XML
  file whose root is ``<mujoco>``, and they compose and compile into a quadmj quadrotor (the
  body, sites, actuators, numerics and sensors the plant needs). MuJoCo's warnings are
  captured, so no ``MUJOCO_LOG.TXT``.
* :func:`estimate` / :func:`check_resources`: the memory an in-memory episode needs and the disk
  the recording needs, against what the machine has.

Each failure is a :class:`~quadmj.errors.ConfigError`, one line naming the file (or ``--out``),
the key and the problem; the command line exits 2.
"""

from __future__ import annotations

import errno
import os
import shutil
import stat
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from quadmj.errors import ConfigError
from quadmj.resources import default_vehicle
from quadmj.rows import row_width

__all__ = [
    "OUTPUT_SUFFIXES",
    "Estimate",
    "check_model",
    "check_output_dir",
    "check_output_names",
    "check_recording_enabled",
    "check_resources",
    "estimate",
    "memory_available",
]

OUTPUT_SUFFIXES: tuple[str, ...] = (".metrics.json", ".rrd")
"""The files one run writes: ``<name><suffix>`` in ``--out``."""

MEMORY_FACTOR = 2.5
"""In-memory episode bytes per recorded row, in units of the row buffer's ``8 * width`` bytes.

The run loop fills one float64 row of ``width`` columns per step and the episode then derives its
series from them (Euler angles, errors, rotor speeds ...): 1512 B per row for the 704-B rows of the
shipped controllers (2.15x), measured with ``len(ep)`` and ``nbytes`` of every series. Only the
Python API keeps the episode (``simulate.run(keep_episode=True)``); the command line streams."""

RRD_FACTOR = 3.0
"""``.rrd`` bytes per recorded row, in units of ``8 * width``: the streamed recording measured
902 (hover_yaw), 1389 (roll_0p2) and 1575 (helix) bytes per row for 704-byte rows, i.e.
1.28x-2.24x, from the size difference of a 2-s and a 6-s recording."""

RRD_FIXED_BYTES = 1 << 20
"""``.rrd`` bytes independent of the duration (blueprint, meshes, static data: 0.4-0.6 MB)."""


def _os_problem(err: OSError) -> str:
    return err.strerror or str(err)


def check_output_dir(out: Path) -> None:
    """Creates ``out`` if needed and proves it writable by creating a temporary file in it.

    Raises:
      ConfigError: (source ``--out``) it cannot be created, is not a directory, or is not
        writable.
    """
    out = Path(out)
    if out.is_symlink() and not out.exists():
        try:
            os.stat(out)
        except OSError as err:
            if err.errno == errno.ELOOP:
                raise ConfigError("", f"{out}: symlink loop", "--out") from None
        raise ConfigError("", f"{out}: dangling symlink to {os.readlink(out)}", "--out") from None
    try:
        out.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise ConfigError("", f"{out}: exists and is not a directory", "--out") from None
    except NotADirectoryError:
        raise ConfigError(
            "", f"{out}: cannot create it: a parent is a file, not a directory", "--out"
        ) from None
    except OSError as err:
        raise ConfigError("", f"{out}: cannot create it: {_os_problem(err)}", "--out") from None
    try:
        fd, name = tempfile.mkstemp(prefix=".quadmj-preflight-", dir=out)
    except OSError as err:
        raise ConfigError("", f"{out}: not writable: {_os_problem(err)}", "--out") from None
    os.close(fd)
    os.unlink(name)


RERUN_OFF_VALUES = ("0", "false", "off")
"""Values of the ``RERUN`` environment variable that disable Rerun logging (rerun's own rule:
case-insensitive; "1", "true", "on" enable it, anything else leaves the default, enabled)."""


def check_recording_enabled() -> None:
    """Refuses to start runs that must write ``.rrd`` files while ``RERUN`` disables Rerun.

    Raises:
      ConfigError: (source ``RERUN``, the environment variable).
    """
    value = os.environ.get("RERUN")
    if value is not None and value.strip().lower() in RERUN_OFF_VALUES:
        raise ConfigError(
            "",
            f"expected Rerun logging enabled to write the .rrd recordings, got RERUN={value!r}; "
            "unset it, or pass --no-record",
            "RERUN",
        )


def _name_max(out: Path) -> int:
    try:
        return int(os.pathconf(out, "PC_NAME_MAX"))
    except (OSError, ValueError):
        return 255  # POSIX file systems without pathconf support: the common limit


def check_output_names(out: Path, name: str, source: str, key: str = "name") -> None:
    """Checks the files a run of scenario ``name`` will create in ``out``: valid names, no
    obstacle.

    The names are those of :class:`quadmj.outputs.RunOutputs`: ``<name>.rrd``,
    ``<name>.metrics.json``, their temporaries and the ``.<name>.lock`` of the pair.

    Raises:
      ConfigError: at ``key`` of ``source``, the name holds ``/`` or NUL, or a file name would be
        longer than the file system's ``NAME_MAX``; at ``--out``, one of the final paths exists
        and is a directory or another non-file (a commit would fail after the whole run).
    """
    from quadmj.outputs import RunOutputs

    if not name or "/" in name or "\0" in name or name in (".", ".."):
        raise ConfigError(key, f"expected a file name without '/' or NUL, got {name!r}", source)
    limit = _name_max(out)
    outputs = RunOutputs(out, name)
    finals = (outputs.rrd, outputs.metrics, outputs.lock)
    for path in (*finals, outputs.rrd_tmp, outputs.metrics_tmp):
        size = len(os.fsencode(path.name))
        if size > limit:
            raise ConfigError(
                key,
                f"expected a name whose output files fit the file system's {limit}-byte limit "
                f"(NAME_MAX), got {len(os.fsencode(name))} bytes: '{path.name[:24]}...' would be "
                f"{size} bytes",
                source,
            )
    for path in finals:
        try:
            mode = os.lstat(path).st_mode
        except FileNotFoundError:
            continue
        except OSError as err:
            raise ConfigError(
                "", f"{path}: cannot inspect it: {_os_problem(err)}", "--out"
            ) from None
        if not (stat.S_ISREG(mode) or stat.S_ISLNK(mode)):
            kind = "a directory" if stat.S_ISDIR(mode) else "not a regular file"
            raise ConfigError(
                "", f"{path}: expected a file (or nothing) there, got {kind}; remove it", "--out"
            )


def check_model(
    path: Path,
    source: str,
    key: str = "plant.model",
    vehicle: Path | None = None,
    vehicle_source: str | None = None,
    vehicle_key: str = "plant.vehicle",
) -> None:
    """Checks that ``path`` (with ``vehicle`` attached) compiles into a quadmj quadrotor.

    Each file must be a regular, well-formed XML file with a ``<mujoco>`` root (parsed by Python
    first: cheap, and it names the line of a syntax error); MuJoCo then composes and compiles
    them with its warnings captured (no ``MUJOCO_LOG.TXT``), and the plant's own checks find the
    body, sites, actuators, numerics and sensors it needs (one line naming what is missing).

    Args:
      path: the scene (``plant.model``).
      source: where ``key`` was set (the file, or the ``--set`` override).
      vehicle: the vehicle attached into the scene (``plant.vehicle``), if any; a problem of the
        vehicle, or of the composed model, is reported at ``vehicle_key`` of ``vehicle_source``.

    Raises:
      ConfigError: at ``key`` of ``source`` (or ``vehicle_key``).
    """
    _check_xml(path, key, source)
    where, blame = (key, source), path
    if vehicle is not None:
        where, blame = (vehicle_key, vehicle_source or source), vehicle
        _check_xml(vehicle, *where)

    from quadmj.plant import ModelError, Plant, compile_spec, load_spec, vehicle_params

    try:
        spec = load_spec(path, vehicle)
        try:
            model = compile_spec(spec)
        except ValueError as exc:
            raise ModelError(f"does not compile: {exc}") from exc
        vehicle_params(model)
        Plant(model)
    except ModelError as exc:
        problem = f"not a quadmj quadrotor model: {' '.join(str(exc).split())}"
        raise ConfigError(where[0], f"{blame}: {problem}", where[1]) from None


def _check_xml(path: Path, key: str, source: str) -> None:
    """``path`` is a regular, well-formed XML file whose root is ``<mujoco>``."""

    def bad(problem: str) -> ConfigError:
        return ConfigError(key, f"{path}: {problem}", source)

    try:
        st = os.stat(path)
    except OSError as err:
        if err.errno == errno.ELOOP:
            raise bad("symlink loop (too many levels of symbolic links)") from None
        raise bad(f"cannot read it: {_os_problem(err)}") from None
    if stat.S_ISDIR(st.st_mode):
        raise bad("is a directory, not a model file")
    if not stat.S_ISREG(st.st_mode):
        raise bad("is not a regular file (a FIFO, device or socket)")
    try:
        with open(path, "rb", buffering=0, opener=_nonblocking) as f:
            root = ET.parse(f).getroot()
    except ET.ParseError as err:
        raise bad(f"expected an MJCF (XML) file, got malformed XML: {err}") from None
    except OSError as err:
        raise bad(f"cannot read it: {_os_problem(err)}") from None
    if root.tag != "mujoco":
        raise bad(f"expected an MJCF file with a <mujoco> root element, got <{root.tag}>")


def _nonblocking(path: str, flags: int) -> int:
    return os.open(path, flags | getattr(os, "O_NONBLOCK", 0))


@dataclass(frozen=True)
class Estimate:
    """What one run will need.

    Attributes:
      rows: recorded rows (physics steps, or fewer with a recording rate).
      memory_bytes: memory of the in-memory episode.
      disk_bytes: size of the recording (``.rrd`` plus metrics).
    """

    rows: int
    memory_bytes: int
    disk_bytes: int


def estimate(scenario) -> Estimate:
    """Rows, in-memory episode bytes and recording bytes of a scenario's run (upper estimates)."""
    from quadmj.controllers import registry

    steps = round(scenario.duration / scenario.timestep) + 1
    record_rate = getattr(scenario, "record_rate", None)
    rows = steps if not record_rate else min(steps, round(scenario.duration * record_rate) + 1)
    cls = registry.get(scenario.controller.name)
    # the air columns (quadmj.rows.AIR_LAYOUT) unless the plant surely has no air model: the
    # paper's vehicle (no aerodynamic numerics) or plant.aerodynamics: off (an upper estimate)
    air = scenario.plant.aerodynamics
    no_air = (air is not None and air.off) or scenario.plant.vehicle == default_vehicle()
    width = row_width(cls.signal_sizes, air=not no_air)
    memory = int(steps * 8 * width * MEMORY_FACTOR)
    disk = int(rows * 8 * width * RRD_FACTOR) + RRD_FIXED_BYTES
    return Estimate(rows=rows, memory_bytes=memory, disk_bytes=disk)


def memory_available() -> int | None:
    """Bytes of memory available to a new allocation (``MemAvailable``), None if unknown."""
    try:
        with open("/proc/meminfo") as f:
            for line in f:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except (OSError, ValueError, IndexError):
        pass
    try:
        return os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError, AttributeError):
        return None


def _gb(n: float) -> str:
    return f"{n / 1e9:.3g} GB" if n >= 1e8 else f"{n / 1e6:.3g} MB"


def check_resources(
    scenarios: Sequence,
    sources: Sequence[str],
    out: Path | None,
    *,
    in_memory: bool,
    duration_sources: Sequence[str] | None = None,
) -> None:
    """Refuses runs whose episode cannot fit in memory or whose recordings cannot fit on disk.

    Args:
      scenarios: the scenarios about to run, one after the other.
      sources: the file each came from (for the messages).
      out: the output directory, or None when nothing is written.
      in_memory: the run keeps its whole episode in memory (the Python API, or a run loop that
        does not stream).
      duration_sources: per scenario, the source that set ``duration`` (``--set`` or the file);
        default: ``sources``.

    Raises:
      ConfigError: at ``duration`` of the scenario that does not fit, or at ``--out`` when the
        batch as a whole does not fit on disk.
    """
    where = list(duration_sources or sources)
    estimates = [estimate(s) for s in scenarios]
    if in_memory:
        avail = memory_available()
        for s, e, src in zip(scenarios, estimates, where, strict=True):
            if avail is not None and e.memory_bytes > avail:
                raise ConfigError(
                    "duration",
                    f"expected a run whose episode fits in memory, got {s.duration:g} s = "
                    f"{e.rows} rows needing about {_gb(e.memory_bytes)}, with {_gb(avail)} "
                    "available; shorten the run",
                    src,
                )
    if out is None:
        return
    free = shutil.disk_usage(out).free
    for s, e, src in zip(scenarios, estimates, where, strict=True):
        if e.disk_bytes > free:
            raise ConfigError(
                "duration",
                f"expected a recording that fits on disk, got {s.duration:g} s = {e.rows} rows "
                f"needing about {_gb(e.disk_bytes)}, with {_gb(free)} free in {out}; shorten "
                "the run, record at a lower rate or pass --no-record",
                src,
            )
    total = sum(e.disk_bytes for e in estimates)
    if total > free:
        raise ConfigError(
            "",
            f"{out}: expected room for {len(estimates)} recordings, got about {_gb(total)} "
            f"needed and {_gb(free)} free; run fewer scenarios or free space",
            "--out",
        )
