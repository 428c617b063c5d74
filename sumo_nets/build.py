"""Build a built-in network with its bus lines into a cache directory.

One job: turn a network's line data (``sumo_nets/<name>/lines.toml``) and the
SUMO net it names into three files SUMO reads (the net, an additional file of
``<busStop>`` elements, a route file of the line routes) plus ``lines.json``,
the resolved lines for :func:`sumo_nets.lines.load_lines`. The build is
deterministic and cached by a hash of the input bytes and this code.

Networks built from real data that a user's clone does not have (``monaco``:
MoST's OpenStreetMap extracts in ``<repo>/../shared/data/most``) are listed in
:data:`DATA_NETWORKS`; :mod:`sumo_nets.monaco` turns them into the same
:class:`NetworkSpec` with complete round-trip edge lists, and this module
writes the same files for them.

The via edges of a line are expanded to a full edge list by the deterministic
bus path search of :mod:`sumo_nets.paths`. Besides names, :func:`build_network`
takes the path of a network folder (what ``python -m sumo_nets import`` writes;
a build entry is one too), loaded by :func:`load_network_folder`.
"""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Mapping
from xml.sax.saxutils import quoteattr

from ecp.errors import InputError
from sumo_nets.cache import content_hash, entry_dir, publish_entry
from sumo_nets.lines import BusLine, BusStop, load_lines
from sumo_nets.paths import _VCLASS, _bus_path  # noqa: F401  (re-exported)

__all__ = [
    "BuiltNetwork",
    "DATA_NETWORKS",
    "NETWORKS",
    "build_network",
    "is_network_folder",
    "known_networks",
    "load_network_folder",
    "network_spec",
    "route_via",
]

_PKG_DIR = Path(__file__).resolve().parent
#: Built-in networks: name -> line data file.
NETWORKS: Mapping[str, Path] = {"adlershof": _PKG_DIR / "adlershof" / "lines.toml"}
#: Networks built from ``<repo>/../shared/data`` by their own module: name -> module.
DATA_NETWORKS: Mapping[str, str] = {"monaco": "sumo_nets.monaco"}
#: Networks made by the city importer (:mod:`sumo_nets.city_import`) from an OSM extract and a
#: GTFS feed that their module names (``city_sources()``, ``data_available()``): name -> module.
IMPORTED_NETWORKS: Mapping[str, str] = {"helsinki": "sumo_nets.helsinki"}
#: The importer's modules: their bytes are part of an imported network's cache key.
_IMPORTER_MODULES = ("city_import", "gtfs", "gtfs_extras", "import_plan", "import_report", "network_folder",
                     "matching", "osm_import", "patterns", "roundtrip", "service", "starter", "lines", "paths", "sumo_tools")

# Bump when the output format or routing changes (the source bytes of this
# module are hashed too; the constant documents intent).
_CODE_VERSION = "1"



@dataclass(frozen=True)
class StopSpec:
    """A bus stop as written in the line data (lengths in m)."""

    stop_id: str
    name: str
    edge_id: str
    end_pos_m: float
    length_m: float


@dataclass(frozen=True)
class LineSpec:
    """A bus line as written in the line data."""

    line_id: str
    name: str
    description: str
    via_edges: tuple[str, ...]
    stop_ids: tuple[str, ...]
    terminal_stop_id: str
    charger_stop_id: str
    dwell_s: float


@dataclass(frozen=True)
class NetworkSpec:
    """Parsed line data of one built-in network."""

    name: str
    description: str
    net_path: Path
    stops: tuple[StopSpec, ...]
    lines: tuple[LineSpec, ...]
    source_file: Path
    #: True when ``via_edges`` already list every edge of the round trip (no routing).
    routed: bool = False
    #: Extra inputs of the cache key (besides ``source_file`` and ``net_path``).
    extra_inputs: tuple[Path, ...] = ()
    #: What the manifest names as the net's source; default: its path under SUMO_HOME.
    source_net: str = ""


@dataclass(frozen=True)
class BuiltNetwork:
    """A built network in its cache directory.

    Attributes
    ----------
    name : str
        Network name (``"adlershof"``).
    directory : Path
        Cache entry holding all files below.
    net_file, stops_file, routes_file, lines_file : Path
        SUMO net, ``<busStop>`` additional file, ``<route>`` file, resolved lines (JSON).
    lines : tuple of BusLine
        The lines, in data-file order.
    proj_parameter : str
        PROJ string of the net's projection (SUMO ``projParameter``).
    net_offset_m : tuple of float
        SUMO ``netOffset`` (x, y), m: net x/y = projected x/y + offset.
    conv_boundary_m : tuple of float
        Net extent (xmin, ymin, xmax, ymax) in net coordinates, m.
    orig_boundary_deg : tuple of float
        Net extent (lon_min, lat_min, lon_max, lat_max), degrees.
    from_cache : bool
        True when this call reused an existing entry.
    """

    name: str
    directory: Path
    net_file: Path
    stops_file: Path
    routes_file: Path
    lines_file: Path
    lines: tuple[BusLine, ...]
    proj_parameter: str
    net_offset_m: tuple[float, float]
    conv_boundary_m: tuple[float, float, float, float]
    orig_boundary_deg: tuple[float, float, float, float]
    from_cache: bool = False

    def line(self, line_id: str) -> BusLine:
        """The line ``line_id``; InputError naming the known ids otherwise."""
        for ln in self.lines:
            if ln.line_id == line_id:
                return ln
        known = ", ".join(ln.line_id for ln in self.lines)
        raise InputError(f"network {self.name!r}: unknown line {line_id!r} (known: {known})")


def _data_module(name: str):
    import importlib

    return importlib.import_module({**DATA_NETWORKS, **IMPORTED_NETWORKS}[name])


def known_networks() -> tuple[str, ...]:
    """Names of the networks that can be built here, sorted.

    A :data:`DATA_NETWORKS` entry is listed only where its data exists.
    """
    data = [*DATA_NETWORKS, *IMPORTED_NETWORKS]
    return tuple(sorted([*NETWORKS, *(n for n in data if _data_module(n).data_available())]))


def _sumo_home() -> Path:
    import sumo  # the eclipse-sumo wheel; imported late so the module imports without it

    return Path(sumo.SUMO_HOME)


# ---------------------------------------------------------------- TOML parsing
def _take(table: Mapping[str, Any], where: str, required: dict[str, type], optional: dict[str, type]) -> dict:
    unknown = sorted(set(table) - set(required) - set(optional))
    if unknown:
        raise InputError(f"{where}: unknown key {unknown[0]!r}")
    out = {}
    for key, typ in {**required, **optional}.items():
        if key not in table:
            if key in required:
                raise InputError(f"{where}: missing key {key!r}")
            continue
        val = table[key]
        if typ is float and isinstance(val, int) and not isinstance(val, bool):
            val = float(val)
        if not isinstance(val, typ):
            raise InputError(f"{where}: key {key!r} must be {typ.__name__}, got {type(val).__name__}")
        if typ is float and not math.isfinite(val):
            raise InputError(f"{where}: key {key!r} must be finite, got {val}")
        out[key] = val
    return out


def network_spec(name: str, cache_dir: str | os.PathLike | None = None) -> NetworkSpec:
    """Parse the line data of the built-in network ``name``.

    For a :data:`DATA_NETWORKS` entry this builds its net (cached under
    ``cache_dir``, see :func:`build_network`) and matches its lines.

    Raises
    ------
    InputError
        Unknown name (the message lists the known names) or malformed data.
    """
    if name in DATA_NETWORKS:
        return _data_module(name).network_spec(cache_dir)
    if name not in NETWORKS:
        raise InputError(f"unknown network {name!r} (known: {', '.join(known_networks())})")
    path = NETWORKS[name]
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{path}: cannot read line data: {exc}") from None
    top = _take(doc, str(path), {"network": dict, "stop": list, "line": list}, {})
    net = _take(top["network"], f"{path} [network]", {"name": str, "description": str, "sumo_net": str}, {})
    if net["name"] != name:
        raise InputError(f"{path} [network]: name {net['name']!r} does not match {name!r}")
    net_path = _sumo_home() / net["sumo_net"]
    if not net_path.is_file():
        raise InputError(f"{path} [network]: sumo_net {net['sumo_net']!r} not found under SUMO_HOME ({net_path})")
    stops = []
    for i, raw in enumerate(top["stop"]):
        s = _take(raw, f"{path} [[stop]] #{i}", {"id": str, "name": str, "edge": str, "end_pos_m": float},
                  {"length_m": float})
        length = s.get("length_m", 20.0)
        if length <= 0 or s["end_pos_m"] < length:
            raise InputError(f"{path} stop {s['id']!r}: need 0 < length_m <= end_pos_m, got {length}, {s['end_pos_m']}")
        stops.append(StopSpec(s["id"], s["name"], s["edge"], s["end_pos_m"], length))
    ids = [s.stop_id for s in stops]
    if len(set(ids)) != len(ids):
        raise InputError(f"{path}: duplicate stop id")
    lines = []
    for i, raw in enumerate(top["line"]):
        w = f"{path} [[line]] #{i}"
        ln = _take(raw, w, {"id": str, "name": str, "description": str, "via_edges": list, "stops": list,
                            "terminal_stop": str, "charger_stop": str}, {"dwell_s": float})
        for key in ("via_edges", "stops"):
            if len(ln[key]) < 2 or not all(isinstance(v, str) for v in ln[key]):
                raise InputError(f"{w}: {key} must list at least two strings")
        for sid in [*ln["stops"], ln["terminal_stop"], ln["charger_stop"]]:
            if sid not in ids:
                raise InputError(f"{w} ({ln['id']}): unknown stop {sid!r}")
        if ln["stops"][0] != ln["terminal_stop"] or ln["stops"][-1] != ln["terminal_stop"]:
            raise InputError(f"{w} ({ln['id']}): a round trip must start and end at terminal_stop")
        dwell = ln.get("dwell_s", 7.0)
        if dwell < 0:
            raise InputError(f"{w} ({ln['id']}): dwell_s must be >= 0, got {dwell}")
        lines.append(LineSpec(ln["id"], ln["name"], ln["description"], tuple(ln["via_edges"]),
                              tuple(ln["stops"]), ln["terminal_stop"], ln["charger_stop"], dwell))
    if len({ln.line_id for ln in lines}) != len(lines):
        raise InputError(f"{path}: duplicate line id")
    return NetworkSpec(name, net["description"], net_path, tuple(stops), tuple(lines), path)


# --------------------------------------------------------------------- routing
def route_via(net, via_edges) -> tuple[str, ...]:
    """Expand via edges to a connected bus route (deterministic).

    Parameters
    ----------
    net : sumolib.net.Net
        The network.
    via_edges : sequence of str
        Edges the route passes in order; consecutive ones are joined by the
        least-cost bus path.

    Returns
    -------
    tuple of str
        Edge ids, starting with ``via_edges[0]`` and ending with ``via_edges[-1]``.
    """
    for eid in via_edges:
        if not net.hasEdge(eid):
            raise InputError(f"via edge {eid!r} is not in the net")
        if not net.getEdge(eid).allows(_VCLASS):
            raise InputError(f"via edge {eid!r} does not allow buses")
    out = [via_edges[0]]
    for a, b in zip(via_edges, via_edges[1:]):
        out.extend(_bus_path(net, a, b)[1:])
    return tuple(out)


def _bus_lane(edge):
    """Rightmost lane of ``edge`` that allows buses (SUMO lane 0 is rightmost)."""
    for lane in edge.getLanes():
        if lane.allows(_VCLASS):
            return lane
    raise InputError(f"edge {edge.getID()!r} has no lane allowing buses")


def _check_connected(net, line_id: str, edges) -> tuple[str, ...]:
    for a, b in zip(edges, edges[1:]):
        if net.getEdge(b) not in net.getEdge(a).getAllowedOutgoing(_VCLASS):
            raise InputError(f"line {line_id}: edge {b!r} does not follow {a!r} for buses")
    return tuple(edges)


def _resolve_line(net, spec: NetworkSpec, ln: LineSpec) -> BusLine:
    edges = _check_connected(net, ln.line_id, ln.via_edges) if spec.routed else route_via(net, ln.via_edges)
    by_id = {s.stop_id: s for s in spec.stops}
    stops = []
    idx, last_pos = 0, -math.inf
    for sid in ln.stop_ids:
        s = by_id[sid]
        j = idx
        while j < len(edges) and not (edges[j] == s.edge_id and (j > idx or s.end_pos_m > last_pos)):
            j += 1
        if j == len(edges):
            raise InputError(f"line {ln.line_id}: stop {sid!r} (edge {s.edge_id!r}) is not on the route after the previous stop")
        edge = net.getEdge(s.edge_id)
        if s.end_pos_m > edge.getLength():
            raise InputError(f"stop {sid!r}: end_pos_m {s.end_pos_m} beyond edge length {edge.getLength():.2f}")
        lane = _bus_lane(edge)
        stops.append(BusStop(sid, s.name, s.edge_id, lane.getID(), round(s.end_pos_m - s.length_m, 2),
                             round(s.end_pos_m, 2), j))
        idx, last_pos = j, s.end_pos_m
    return BusLine(ln.line_id, ln.name, ln.description, edges, tuple(stops), ln.terminal_stop_id,
                   ln.charger_stop_id, ln.dwell_s)


# --------------------------------------------------------------------- writing
def _stops_xml(spec: NetworkSpec, lines: tuple[BusLine, ...], net) -> str:
    serving: dict[str, list[str]] = {}
    for ln in lines:
        for s in ln.stops:
            serving.setdefault(s.stop_id, [])
            if ln.line_id not in serving[s.stop_id]:
                serving[s.stop_id].append(ln.line_id)
    rows = ['<?xml version="1.0" encoding="UTF-8"?>', f"<!-- bus stops of the built-in network {spec.name!r} -->",
            "<additional>"]
    for s in spec.stops:
        if s.stop_id not in serving:
            continue  # sumo rejects lines=""; an unserved stop is simply not written
        lane = _bus_lane(net.getEdge(s.edge_id))
        rows.append(f'    <busStop id={quoteattr(s.stop_id)} lane={quoteattr(lane.getID())} '
                    f'startPos="{s.end_pos_m - s.length_m:.2f}" endPos="{s.end_pos_m:.2f}" '
                    f'name={quoteattr(s.name)} lines={quoteattr(" ".join(serving[s.stop_id]))}/>')
    rows.append("</additional>")
    return "\n".join(rows) + "\n"


def _routes_xml(spec: NetworkSpec, lines: tuple[BusLine, ...]) -> str:
    rows = ['<?xml version="1.0" encoding="UTF-8"?>',
            f"<!-- one round trip per line of {spec.name!r}; a bus departs at departPos = the terminal's endPos -->",
            "<routes>",
            '    <vType id="bus" vClass="bus" length="12.00" guiShape="bus"/>']
    for ln in lines:
        rows.append(f'    <route id={quoteattr("line_" + ln.line_id)} edges={quoteattr(" ".join(ln.edges))}>')
        for s in ln.stops[1:]:  # the first stop is where the bus departs
            park = ' parking="true"' if s is ln.stops[-1] else ""
            rows.append(f'        <stop busStop={quoteattr(s.stop_id)} duration="{ln.dwell_s:g}"{park}/>')
        rows.append("    </route>")
    rows.append("</routes>")
    return "\n".join(rows) + "\n"


def _location(net) -> dict:
    # sumolib keeps the <location> attributes only in this private dict
    loc = net._location
    return {
        "proj_parameter": loc["projParameter"],
        "net_offset_m": [float(v) for v in loc["netOffset"].split(",")],
        "conv_boundary_m": [float(v) for v in loc["convBoundary"].split(",")],
        "orig_boundary_deg": [float(v) for v in loc["origBoundary"].split(",")],
    }


def _inputs_digest(spec: NetworkSpec) -> str:
    code = [Path(__file__).read_bytes(), (_PKG_DIR / "lines.py").read_bytes(), (_PKG_DIR / "paths.py").read_bytes(),
            _CODE_VERSION.encode()]
    extra = [p.read_bytes() for p in spec.extra_inputs]
    return content_hash([spec.name.encode(), spec.source_file.read_bytes(), spec.net_path.read_bytes(), *code,
                         *extra])


def _from_dir(name: str, directory: Path, from_cache: bool) -> BuiltNetwork:
    manifest = json.loads((directory / "manifest.json").read_text(encoding="utf-8"))
    loc = manifest["location"]
    stub = BuiltNetwork(name, directory, directory / manifest["net_file"], directory / manifest["stops_file"],
                        directory / manifest["routes_file"], directory / manifest["lines_file"], (),
                        loc["proj_parameter"], tuple(loc["net_offset_m"]), tuple(loc["conv_boundary_m"]),
                        tuple(loc["orig_boundary_deg"]), from_cache)
    return BuiltNetwork(**{**stub.__dict__, "lines": load_lines(stub)})


def _looks_like_path(name: str) -> bool:
    return "/" in name or "\\" in name or name.startswith(".") or Path(name).is_dir()


def is_network_folder(path: str | os.PathLike) -> bool:
    """True when ``path`` is a network folder (a directory holding ``manifest.json``)."""
    try:
        return (Path(path) / "manifest.json").is_file()
    except (OSError, ValueError):
        return False


def load_network_folder(path: str | os.PathLike) -> BuiltNetwork:
    """Load a network folder written by the importer (or a build cache entry).

    The :class:`BuiltNetwork` is named by ``str(path)`` as given, so a scenario whose
    ``network`` is that path matches it.

    Raises
    ------
    InputError
        ``path`` is not a directory with a readable ``manifest.json`` and the files it names.
    """
    directory = Path(path)
    if not directory.is_dir():
        raise InputError(f"network folder {str(path)!r}: no such directory (known networks: "
                         f"{', '.join(known_networks())})")
    if not is_network_folder(directory):
        raise InputError(f"network folder {str(path)!r}: no manifest.json (make one with "
                         f"python -m sumo_nets import)")
    try:
        built = _from_dir(str(path), directory, from_cache=True)
    except (OSError, ValueError, KeyError, TypeError) as exc:
        if isinstance(exc, InputError):
            raise
        raise InputError(f"network folder {str(path)!r}: unreadable manifest.json ({exc})") from None
    for f in (built.net_file, built.stops_file, built.routes_file, built.lines_file):
        if not f.is_file():
            raise InputError(f"network folder {str(path)!r}: {f.name} is missing")
    return built


def _imported(name: str, cache_dir) -> BuiltNetwork:
    """An :data:`IMPORTED_NETWORKS` city: the importer's folder, made once per input and code hash."""
    from sumo_nets.city_import import ImportRequest, import_city

    osm, gtfs = _data_module(name).city_sources()
    code = [(_PKG_DIR / f"{m}.py").read_bytes() for m in _IMPORTER_MODULES]
    digest = content_hash([name.encode(), Path(__file__).read_bytes(), osm.read_bytes(), gtfs.read_bytes(), *code])
    directory = entry_dir(name, digest, cache_dir)
    if (directory / "manifest.json").is_file():
        return _from_dir(name, directory, from_cache=True)
    import_city(ImportRequest(osm, gtfs, directory, cache_dir=Path(cache_dir) if cache_dir else None),
                log=lambda *_: None)
    return _from_dir(name, directory, from_cache=False)


def build_network(name: str, cache_dir: str | os.PathLike | None = None) -> BuiltNetwork:
    """Build (or reuse) the built-in network ``name`` with its bus lines.

    Parameters
    ----------
    name : str
        A name from :func:`known_networks` (``"adlershof"``).
    cache_dir : path-like, optional
        Cache root; default ``$EBUS_CACHE`` or ``~/.cache/ebus-testbed``.
        The entry is ``<root>/nets/<name>/<hash of inputs and code>/``.

    Returns
    -------
    BuiltNetwork
        Paths of the net, stops and routes files, the lines and the projection.

    Raises
    ------
    InputError
        Unknown name (message lists the known names), malformed line data,
        or a line that buses cannot drive.
    """
    if name in IMPORTED_NETWORKS:
        return _imported(name, cache_dir)
    if name not in NETWORKS and name not in DATA_NETWORKS and _looks_like_path(name):
        return load_network_folder(name)
    if name in DATA_NETWORKS:
        # a cache hit must not need netconvert: the module keys the entry on its raw data
        mod = _data_module(name)
        digest = mod.inputs_digest([Path(__file__).read_bytes(), (_PKG_DIR / "lines.py").read_bytes(),
                                    (_PKG_DIR / "paths.py").read_bytes(), _CODE_VERSION.encode()])
        directory = entry_dir(name, digest, cache_dir)
        if (directory / "manifest.json").is_file():
            return _from_dir(name, directory, from_cache=True)
        spec = mod.network_spec(cache_dir)
    else:
        spec = network_spec(name)
        digest = _inputs_digest(spec)
    directory = entry_dir(name, digest, cache_dir)
    if (directory / "manifest.json").is_file():
        return _from_dir(name, directory, from_cache=True)

    import sumolib  # offline net reading only

    net = sumolib.net.readNet(str(spec.net_path), withInternal=True)
    lines = tuple(_resolve_line(net, spec, ln) for ln in spec.lines)
    directory.parent.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=directory.parent))
    try:
        shutil.copyfile(spec.net_path, tmp / "net.net.xml")
        (tmp / "stops.add.xml").write_text(_stops_xml(spec, lines, net), encoding="utf-8")
        (tmp / "lines.rou.xml").write_text(_routes_xml(spec, lines), encoding="utf-8")
        (tmp / "lines.json").write_text(json.dumps([ln.to_json() for ln in lines], indent=1, sort_keys=True) + "\n",
                                        encoding="utf-8")
        manifest = {
            "name": name,
            "description": spec.description,
            "inputs_sha256": digest,
            "source_net": spec.source_net or str(spec.net_path.relative_to(_sumo_home())),
            "net_file": "net.net.xml",
            "stops_file": "stops.add.xml",
            "routes_file": "lines.rou.xml",
            "lines_file": "lines.json",
            "location": _location(net),
        }
        (tmp / "manifest.json").write_text(json.dumps(manifest, indent=1, sort_keys=True) + "\n", encoding="utf-8")
        publish_entry(tmp, directory, "manifest.json")
    finally:
        if tmp.exists():
            shutil.rmtree(tmp, ignore_errors=True)
    return _from_dir(name, directory, from_cache=False)
