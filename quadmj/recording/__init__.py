"""Episode <-> Rerun ``.rrd`` recording.

:func:`write_recording` turns an :class:`~quadmj.episode.Episode` into a file that opens with
``rerun runs/<name>.rrd`` into a ready-made layout (3D view beside the paper's figures);
:func:`read_recording` loads it back into float64 arrays. See ``docs/recording.md`` for the full
list of entities, the blueprint and the recording properties.

What is stored, and how exactly:

* Every ``episode.series[key]`` becomes the entity ``key`` holding ``rr.Scalars`` (float64, one
  row per physics step, one instance per column), written columnar (one chunk per 4096 rows).
  The values round-trip bit-exactly.
* Time is the duration timeline ``sim_time``. Rerun stores durations as int64 **nanoseconds**;
  ``t`` is rounded to the nearest nanosecond on write and divided by 1e9 on read, so the
  round-trip error is at most 0.5 ns plus one float64 rounding (< 1e-9 s for any run shorter
  than ~3 months). The float64 seconds themselves are not stored.
* ``episode.meta`` is stored as recording properties (``/__properties/<key>``): plain scalars as
  a ``value`` field, flat dicts of scalars as one field per item, everything else as a JSON string
  in a ``json`` field. A ``layout`` property (JSON) records how each was encoded and the trailing
  shape of every series, so :func:`read_recording` restores ``meta`` and shapes exactly.
* The 3D scene (``world/...``) and the helper plots (``derived/...``) are for viewing only and
  are decimated or reconstructed; :func:`read_recording` skips them. ``world/`` and ``derived/``
  are therefore reserved and may not be used as series keys.

Quaternions: MuJoCo and :mod:`quadmj` use **w, x, y, z**; Rerun wants **x, y, z, w**. The only
conversions happen in :mod:`quadmj.recording.vehicle` (``_wxyz_to_xyzw``).

Layout of the package: :mod:`~quadmj.recording.writer` (:func:`write_recording`),
:mod:`~quadmj.recording.reader` (:func:`read_recording`, :func:`read_recording_meta`),
:mod:`~quadmj.recording.context` (the one typed description of the run that the others read:
duration, events, camera box, rotor limits), :mod:`~quadmj.recording.events` (the scenario's
instants), :mod:`~quadmj.recording.views` (the helper plots and the sample of the data the layout
may know), :mod:`~quadmj.recording.blueprint` (the default layout),
:mod:`~quadmj.recording.review` (helper-plot rows and markers, chunk by chunk),
:mod:`~quadmj.recording.style` (legend names and colours), :mod:`~quadmj.recording.vehicle` (the
3D scene drawn from the MJCF), :mod:`~quadmj.recording.live` (a live viewer), and ``_format``
(names and encodings they share). Each imports only the ones before it in
``docs/architecture.md``'s picture (writer -> review -> blueprint -> views -> context -> events).
"""

from __future__ import annotations

from quadmj.recording._format import APPLICATION_ID, POSE_RATE_HZ, TIMELINE
from quadmj.recording.reader import read_recording, read_recording_meta
from quadmj.recording.writer import recording_id_for, write_recording

__all__ = [
    "APPLICATION_ID",
    "POSE_RATE_HZ",
    "TIMELINE",
    "read_recording",
    "read_recording_meta",
    "recording_id_for",
    "write_recording",
]
