"""Monaco (MoST) network with its real bus lines (the city's data).

The road net is MoST's ``network.osm`` built with netconvert (MoST's type maps and build
options, ``--osm.elevation`` for lane z); the bus lines are the route relations of its
``pt.osm``, matched to bus lanes by :mod:`sumo_nets.pt_relations` (netconvert's own
public-transport import drops every stop of it). Six real CAM lines become round trips of the
network "monaco" (:mod:`sumo_nets.relation_lines`); :data:`LEFT_OUT` says which line does not.
"""

from __future__ import annotations

import os
from pathlib import Path

from ecp.errors import InputError
from sumo_nets.cache import cache_root, inputs_digest as _digest
from sumo_nets.osm_import import import_osm
from sumo_nets.pt_relations import MatchedNetwork, match_pt_relations
from sumo_nets.relation_lines import RoundTripSpec, round_trip_network
from sumo_nets.shared_data import shared_data_path

__all__ = [
    "DWELL_S",
    "INVENTED_OPERATORS",
    "LEFT_OUT",
    "MAX_CONNECTION_M",
    "MONACO_NETCONVERT_OPTIONS",
    "MONACO_TYPEMAPS",
    "MOST_ORIGIN",
    "ROUND_TRIPS",
    "build_monaco",
    "data_available",
    "inputs_digest",
    "most_data_dir",
    "network_spec",
]

#: MoST's type maps, in the order of its ``most.netcfg``.
MONACO_TYPEMAPS: tuple[str, ...] = (
    "osmNetconvert.typ.xml",
    "osmNetconvertUrbanDe.typ.xml",
    "osmNetconvertPedestrians.typ.xml",
    "osmNetconvertBicycle.typ.xml",
    "osmBidiRailNetconvert.typ.xml",
)

#: Options of MoST's ``most.netcfg`` that still apply (pt output is ours).
MONACO_NETCONVERT_OPTIONS: tuple[str, ...] = (
    "--osm.elevation",
    "--roundabouts.guess",
    "--tls.default-type", "actuated",
    "--tls.min-dur", "5",
    "--tls.max-dur", "30",
    "--junctions.limit-turn-speed", "1",
    "--no-turnarounds.tls",
    "--crossings.guess",
    "--default.crossing-width", "2.0",
)
#: Operators of lines MoST invented (they do not exist in reality).
INVENTED_OPERATORS: tuple[str, ...] = ("MoST",)
#: Where the public original of ``../shared/data/most`` lives (named in the missing-data message).
MOST_ORIGIN = "github.com/lcodeca/MoSTScenario, folder tools/data (commit b29b2f65)"
#: Longest connecting bus path accepted where a line's two directions do not meet, m.
MAX_CONNECTION_M = 1200.0
#: Dwell at each intermediate stop, s (the Adlershof lines' default).
DWELL_S = 7.0
#: The modules whose source is part of the network's cache key (with the data and build code).
_CODE_MODULES = ("monaco", "pt_relations", "relation_lines", "roundtrip", "osm_import", "matching")

#: The real CAM lines as round trips. Lines 4, 5, 6 meet exactly at both ends; 1, 2 and 3 end on
#: the opposite side of the road (or a stop further on) at one or both ends and get a short
#: connecting path. The terminal is where the connection is needed (a terminal loop) or, for
#: 3, 4 and 6, Fontvieille - Centre Commercial, which the three lines share.
ROUND_TRIPS: tuple[RoundTripSpec, ...] = (
    RoundTripSpec("1", "1:SaintRoman", "1:Monaco", "outbound_first",
                  "meets at Saint-Roman; 220 m loop round the Rocher at Monaco Ville"),
    RoundTripSpec("2", "2:Jardin", "2:Monaco", "outbound_first",
                  "1.06 km turn at Jardin Exotique (stops on both sides of the road); 220 m loop at Monaco Ville"),
    RoundTripSpec("3", "3:Otto", "3:Fontvieille", "inbound_last",
                  "750 m turn at Hector Otto; 140 m from Centre Commercial to Port de Fontvieille"),
    RoundTripSpec("4", "4:SaintRoman", "4:Fontvieille", "outbound_first", "meets at both ends"),
    RoundTripSpec("5", "5:Hopital", "5:Larvotto", "outbound_first", "meets at both ends"),
    RoundTripSpec("6", "6:Larvotto", "6:Fontvieille", "outbound_first", "meets at both ends"),
)
#: Real lines with no round trip, and why.
LEFT_OUT: dict[str, str] = {
    "100": ("Lignes d'Azur 100 (Nice - Menton) is cut by the extract at different stops per direction "
            "(Marche towards Menton, Saint-Joseph towards Nice) and no bus path joins them inside it"),
}


def most_data_dir() -> Path:
    """``<repo>/../shared/data/most`` (whether or not it exists)."""
    return shared_data_path("most")


def _data_files(data: Path) -> list[Path]:
    return [data / "network.osm", data / "pt.osm", *(data / "typemap" / t for t in MONACO_TYPEMAPS)]


def data_available() -> bool:
    """True when every input file of the Monaco build is present."""
    return all(p.is_file() for p in _data_files(most_data_dir()))


def _require_data() -> Path:
    data = most_data_dir()
    missing = [p for p in _data_files(data) if not p.is_file()]
    if missing:
        raise InputError(f"network 'monaco' needs MoST's Monaco OSM data in {data} ({missing[0].name} is "
                         f"missing); the public original is {MOST_ORIGIN}")
    return data


def build_monaco(data_dir: os.PathLike | str | None, out_dir: os.PathLike | str) -> MatchedNetwork:
    """Build the Monaco net and match its bus lines (cached under ``out_dir``).

    ``data_dir`` holds ``network.osm``, ``pt.osm`` and ``typemap/`` (MoST's ``tools/data``;
    ``None``: ``<repo>/../shared/data/most``); ``out_dir`` is the cache root of
    :func:`sumo_nets.osm_import.import_osm`.
    """
    data = most_data_dir() if data_dir is None else Path(data_dir)
    for path in _data_files(data):
        if not path.is_file():
            raise InputError(f"{path}: file not found (Monaco data folder {data})")
    net_files = import_osm(data / "network.osm", out_dir, typemap_files=_data_files(data)[2:],
                           name="monaco", netconvert_options=MONACO_NETCONVERT_OPTIONS)
    return match_pt_relations(net_files, data / "pt.osm", "monaco", INVENTED_OPERATORS)


def inputs_digest(code: list[bytes]) -> str:
    """Cache key of the built network: the raw data, :data:`_CODE_MODULES` and the build ``code``."""
    return _digest("monaco", _CODE_MODULES, code, _data_files(_require_data()))


def network_spec(cache_dir=None):
    """The Monaco network as a :class:`sumo_nets.build.NetworkSpec` of :data:`ROUND_TRIPS`.

    Raises
    ------
    InputError
        The data folder is absent (the message names it and the public original).
    """
    data = _require_data()
    return round_trip_network(
        "monaco", "Monaco (MoST OpenStreetMap extract, real CAM lines 1-6 as round trips, lane elevation)",
        build_monaco(data, cache_root(cache_dir) / "imports"), ROUND_TRIPS, city="Monaco", dwell_s=DWELL_S,
        max_connection_m=MAX_CONNECTION_M, source_file=data / "pt.osm", extra_inputs=_data_files(data),
        source_net="../shared/data/most/network.osm via netconvert (MoST type maps, --osm.elevation)")
