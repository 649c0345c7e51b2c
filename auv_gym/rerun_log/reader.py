"""Reading recordings back (Rerun's own reader: rerun.chunk.RrdReader)."""

from __future__ import annotations

import os
import tempfile
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from auv_gym.rerun_log._base import TIMELINE_STEP, _rr
from auv_gym.rerun_log.files import whole_frames_length

if TYPE_CHECKING:
    pass

Array = npt.NDArray[np.float64]


# ---------------------------------------------------------------------------------------
# Reading back (Rerun's own reader: rerun.chunk.RrdReader)
# ---------------------------------------------------------------------------------------
def _load_store(path: Path, store: str) -> list[Any]:
    rr = _rr()
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*no footer.*")
        reader = rr.chunk.RrdReader(path)
        entries = reader.recordings() if store == "recording" else reader.blueprints()
        if not entries:
            return []
        return list(reader.stream(store=entries[0]).collect().stream())


def _rows(col: Any) -> list[Any]:
    return col.to_pylist()


class RecordingReader:
    """Read a recording back through Rerun's reading API (``rerun.chunk.RrdReader``).

    A file whose last message is torn (a writer killed mid-write) is read up to its last
    whole message when ``salvage`` is True (:attr:`salvaged` says so).

    Args:
        path: A ``.rrd`` (or ``.rrd.partial``) file.
        salvage: Read the whole-message prefix of a torn file instead of failing.

    Attributes:
        application_id, recording_id: Of the (first) recording store.
        salvaged: Whether the file had to be cut to its whole messages.
    """

    def __init__(self, path: str | os.PathLike[str], *, salvage: bool = True) -> None:
        rr = _rr()
        self.path = Path(path)
        if not self.path.is_file():
            raise ValueError(f"path: no such file: {self.path}")
        self.salvaged = False
        source = self.path
        tmp: str | None = None
        try:
            try:
                self._chunks = _load_store(source, "recording")
            except RuntimeError:
                if not salvage:
                    raise
                n, _ = whole_frames_length(self.path)
                fd, tmp = tempfile.mkstemp(suffix=".rrd")
                with os.fdopen(fd, "wb") as f, self.path.open("rb") as g:
                    f.write(g.read(n))
                source = Path(tmp)
                self._chunks = _load_store(source, "recording")
                self.salvaged = True
            self._blueprint_chunks = _load_store(source, "blueprint")
            with warnings.catch_warnings():
                warnings.filterwarnings("ignore", message=".*no footer.*")
                recs = rr.chunk.RrdReader(source).recordings()
        finally:
            if tmp is not None:
                os.unlink(tmp)
        self.application_id = recs[0].application_id if recs else None
        self.recording_id = recs[0].recording_id if recs else None
        self._by_entity: dict[str, list[Any]] = {}
        for ch in self._chunks:
            self._by_entity.setdefault(ch.entity_path.lstrip("/"), []).append(ch)

    def entity_paths(self) -> set[str]:
        """Entities holding data (no leading ``/``; Rerun's ``__properties`` left out)."""
        return {e for e in self._by_entity if not e.startswith("__")}

    def _temporal(self, entity: str, component: str, timeline: str) -> tuple[np.ndarray, list]:
        chunks = self._by_entity.get(entity.strip("/"))
        if not chunks:
            raise KeyError(f"entity {entity!r} is not in {self.path}")
        idx: list[Any] = []
        vals: list[Any] = []
        for ch in chunks:
            if ch.is_static:
                continue
            rb = ch.to_record_batch()
            names = rb.schema.names
            if component not in names or timeline not in names:
                continue
            col = rb.column(timeline)
            if str(col.type).startswith("duration"):
                t = np.asarray(col.cast("int64").to_numpy(zero_copy_only=False)) * 1e-9
            else:
                t = np.asarray(col.to_numpy(zero_copy_only=False))
            rows = _rows(rb.column(component))
            keep = [j for j, r in enumerate(rows) if r is not None]
            idx.extend(t[keep].tolist())
            vals.extend(rows[j] for j in keep)
        if not idx:
            raise KeyError(f"entity {entity!r} has no {component!r} on timeline {timeline!r}")
        order = np.argsort(np.asarray(idx), kind="stable")
        return np.asarray(idx)[order], [vals[j] for j in order]

    def component(self, entity: str, component: str, timeline: str = TIMELINE_STEP,
                  ) -> tuple[np.ndarray, list[Any]]:
        """Rows of ``component`` (e.g. ``"Transform3D:translation"``) of ``entity``.

        Returns:
            ``(index, rows)``, sorted by index: seconds for ``sim_time``, integers for a
            sequence timeline; each row is the list of instances logged at that time.
        """
        return self._temporal(entity, component, timeline)

    def scalars(self, entity: str, timeline: str = TIMELINE_STEP) -> tuple[np.ndarray, Array]:
        """The scalar series of ``entity``: ``(index, values)``, values (N,) or (N, k)."""
        t, rows = self._temporal(entity, "Scalars:scalars", timeline)
        v = np.asarray(rows, dtype=np.float64)
        return t, (v[:, 0] if v.ndim == 2 and v.shape[1] == 1 else v)

    def static(self, entity: str, component: str) -> list[Any]:
        """The static value of ``component`` of ``entity`` (last one logged)."""
        for ch in reversed(self._by_entity.get(entity.strip("/"), [])):
            if ch.is_static:
                rb = ch.to_record_batch()
                if component in rb.schema.names:
                    return _rows(rb.column(component))[-1]
        raise KeyError(f"entity {entity!r} has no static {component!r}")

    def num_rows(self, entity: str, timeline: str = TIMELINE_STEP) -> int:
        """Number of temporal rows of ``entity`` on ``timeline``."""
        n = 0
        for ch in self._by_entity.get(entity.strip("/"), []):
            if not ch.is_static and timeline in ch.timeline_names:
                n += ch.num_rows
        return n

    @property
    def recording_name(self) -> str | None:
        """The recording's name (``RecordingInfo:name``), if it was given."""
        try:
            name = self.static("__properties", "RecordingInfo:name")
        except KeyError:
            return None
        return name[0] if isinstance(name, list) else name

    def views(self) -> list[dict[str, Any]]:
        """The blueprint's views: ``{"kind", "name", "origin", "contents", "properties",
        "overrides"}`` each.

        ``properties`` maps ``"<Archetype>:<field>"`` (e.g. ``"TimeAxis:view_range"``,
        ``"PlotLegend:corner"``, ``"EyeControls3D:position"``) to its value as logged;
        ``overrides`` maps an entity path (no leading ``/``) to its overridden components.
        """
        views: dict[str, dict[str, Any]] = {}
        for ch in self._blueprint_chunks:
            path = ch.entity_path.lstrip("/")
            if not path.startswith("view/"):
                continue
            parts = path.split("/")
            rb = ch.to_record_batch()
            view = views.setdefault(parts[1], {"kind": None, "name": None, "origin": None,
                                               "contents": [], "properties": {},
                                               "overrides": {}})
            cols = rb.schema.names
            if "ViewBlueprint:class_identifier" in cols:
                view["kind"] = _rows(rb.column("ViewBlueprint:class_identifier"))[-1][0]
            if "ViewBlueprint:display_name" in cols:
                view["name"] = _rows(rb.column("ViewBlueprint:display_name"))[-1][0]
            if "ViewBlueprint:space_origin" in cols:
                view["origin"] = _rows(rb.column("ViewBlueprint:space_origin"))[-1][0]
            if len(parts) == 3 and parts[2] == "ViewContents" and "ViewContents:query" in cols:
                view["contents"] = list(_rows(rb.column("ViewContents:query"))[-1])
            elif len(parts) == 3:
                for c in cols:
                    if c.startswith(parts[2] + ":"):
                        view["properties"][c] = _rows(rb.column(c))[-1]
            elif len(parts) > 4 and parts[2:4] == ["ViewContents", "overrides"]:
                ent = "/".join(parts[4:parts.index("visualizers")] if "visualizers" in parts
                               else parts[4:])
                for c in cols:
                    if ":" in c and not c.startswith(("ActiveVisualizers", "Visualizer")):
                        view["overrides"].setdefault(ent, {})[c] = _rows(rb.column(c))[-1]
        return list(views.values())


def read_scalars(path: str | os.PathLike[str], entity: str,
                 timeline: str = TIMELINE_STEP) -> tuple[np.ndarray, Array]:
    """``(index, values)`` of the scalar series ``entity`` in the recording at ``path``."""
    return RecordingReader(path).scalars(entity, timeline)
