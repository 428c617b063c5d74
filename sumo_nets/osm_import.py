"""Import an OpenStreetMap extract into a SUMO network with netconvert.

One job: turn a local ``.osm`` / ``.osm.pbf`` file into a SUMO net plus the bus
stops and public-transport lines netconvert finds, reproducibly and cached by
content hash. Nothing is ever downloaded.

Known SUMO 1.28 problems handled here:

* netconvert writes ``lines=""`` on bus stops that no line serves, and ``sumo``
  rejects the empty attribute ("Attribute 'lines' ... is empty"): the attribute
  is dropped (so is an empty ``name=""``, rejected the same way).
* every output starts with a comment holding a time stamp and the absolute
  paths of the call, so the files would differ between runs and cache dirs:
  that leading comment is stripped.
* the netconvert of the eclipse-sumo wheel finds ``proj.db`` only through
  ``PROJ_LIB`` (``PROJ_DATA`` alone still prints "Cannot find proj.db"), so
  both are set.
"""

from __future__ import annotations

import hashlib
import json
import os
import re
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Iterable, Sequence

from ecp.errors import InputError
from sumo_nets.cache import publish_entry
from sumo_nets.sumo_tools import netconvert_path, sumo_home, sumo_tool_env  # noqa: F401  (re-exported)

__all__ = [
    "ImportedNetwork",
    "PT_OPTIONS",
    "import_osm",
    "netconvert_path",
    "sumo_home",
    "sumo_tool_env",
]

#: Options for every import: public transport, cleaning, traffic lights, names.
PT_OPTIONS: tuple[str, ...] = (
    "--osm.stop-output.length", "20",
    "--ptstop-output.no-bidi",
    "--ptline-clean-up",
    "--geometry.remove",
    "--ramps.guess",
    "--junctions.join",
    "--tls.guess-signals",
    "--tls.discard-simple",
    "--tls.join",
    "--output.street-names",
    "--output.original-names",
)

# Bump when the post-processing changes, so old cache entries are not reused.
_PIPELINE_VERSION = "2"
_MANIFEST = "import.json"


@dataclass(frozen=True)
class ImportedNetwork:
    """Files of one imported network.

    Attributes
    ----------
    net_file : Path
        SUMO network (``*.net.xml``).
    stops_file : Path
        Additional file with the ``busStop`` elements netconvert found.
    lines_file : Path
        netconvert's ``ptLines`` file (lines with their stops and edges).
    name : str
        Short name used as file prefix.
    """

    net_file: Path
    stops_file: Path
    lines_file: Path
    name: str

    def __post_init__(self) -> None:
        for field in ("net_file", "stops_file", "lines_file"):
            value = getattr(self, field)
            if not isinstance(value, Path):
                raise InputError(f"ImportedNetwork.{field}: expected a Path, got {value!r}")
        if not self.name or not re.fullmatch(r"[A-Za-z0-9_.-]+", self.name):
            raise InputError(
                f"ImportedNetwork.name: {self.name!r} must be non-empty letters, digits, '_', '.', '-'"
            )


def _first_error(text: str) -> str:
    """First ``Error:`` line of a SUMO log, joined with its indented details."""
    lines = text.splitlines()
    for i, line in enumerate(lines):
        if "Error:" in line:
            parts = [line[line.index("Error:"):].strip()]
            for cont in lines[i + 1 : i + 3]:
                if cont.startswith(" ") and cont.strip():
                    parts.append(cont.strip())
            return " ".join(parts)
    tail = [ln.strip() for ln in lines if ln.strip()]
    return tail[-1] if tail else "no message"


def _hash_inputs(files: Iterable[Path], options: Sequence[str]) -> str:
    h = hashlib.sha256()
    h.update(_PIPELINE_VERSION.encode())
    h.update(_netconvert_version().encode())
    for f in files:
        h.update(b"\0file\0")
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
    h.update(b"\0options\0" + "\0".join(options).encode())
    return h.hexdigest()


def _netconvert_version() -> str:
    exe = netconvert_path()
    if not exe.is_file():
        raise InputError(f"netconvert not found at {exe}: install eclipse-sumo==1.28.0")
    out = subprocess.run(
        [str(exe), "--version"], capture_output=True, text=True, env=sumo_tool_env(), check=False
    )
    return out.stdout.splitlines()[0].strip() if out.stdout else "unknown"


def _pbf_to_osm(pbf: Path, out: Path) -> None:
    """Write an OSM PBF as OSM XML (netconvert reads only XML)."""
    import osmium

    try:
        writer = osmium.SimpleWriter(str(out), overwrite=True)
        try:
            for obj in osmium.FileProcessor(str(pbf)):
                writer.add(obj)
        finally:
            writer.close()
    except (RuntimeError, ValueError, OSError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        raise InputError(f"{pbf}: cannot read OSM PBF: {msg}") from None


_HEADER_COMMENT = re.compile(rb"\A(<\?xml[^>]*\?>\s*)<!--.*?-->\s*", re.S)
# sumo rejects empty attributes on stopping places; lines="" and name="" carry nothing.
_EMPTY_LINES = re.compile(rb'\s+(?:lines|name)=""')


def _normalise(path: Path, *, drop_empty_lines: bool = False) -> None:
    """Strip the run-dependent header comment; optionally drop ``lines=""``."""
    data = path.read_bytes()
    data = _HEADER_COMMENT.sub(rb"\1", data, count=1)
    if drop_empty_lines:
        data = _EMPTY_LINES.sub(b"", data)
    path.write_bytes(data)


def _as_paths(osm_file: os.PathLike | str | Sequence[os.PathLike | str]) -> list[Path]:
    if isinstance(osm_file, (str, os.PathLike)):
        return [Path(osm_file)]
    return [Path(p) for p in osm_file]


def import_osm(
    osm_file: os.PathLike | str | Sequence[os.PathLike | str],
    out_dir: os.PathLike | str,
    *,
    typemap_files: Sequence[os.PathLike | str] | None = None,
    name: str | None = None,
    netconvert_options: Sequence[str] = (),
) -> ImportedNetwork:
    """Build a SUMO network, bus stops and pt lines from local OSM data.

    Parameters
    ----------
    osm_file : path or sequence of paths
        ``.osm`` (XML) or ``.osm.pbf`` file(s); PBF is converted to XML with
        pyosmium first.
    out_dir : path
        Cache root; the result goes to ``out_dir/<name>-<hash16>/``, where the
        hash covers the input bytes, type maps, options and netconvert version.
        An existing complete entry is reused without running netconvert.
    typemap_files : sequence of paths, optional
        netconvert type maps (``--type-files``); default: netconvert's own.
    name : str, optional
        File prefix; default: the first input's stem.
    netconvert_options : sequence of str
        Further netconvert options appended after :data:`PT_OPTIONS`.

    Returns
    -------
    ImportedNetwork

    Raises
    ------
    InputError
        Missing input, unreadable PBF, or netconvert failing (message names the
        file and netconvert's first error line).
    """
    inputs, typemaps, name = _check_import_inputs(osm_file, typemap_files, name)
    options = tuple(PT_OPTIONS) + tuple(str(o) for o in netconvert_options)
    # Type-map names go in the key too: their order matters to netconvert.
    key = _hash_inputs(inputs + typemaps, options + tuple(t.name for t in typemaps))
    root = Path(out_dir)
    final = root / f"{name}-{key[:16]}"
    result = ImportedNetwork(
        net_file=final / f"{name}.net.xml",
        stops_file=final / f"{name}.stops.add.xml",
        lines_file=final / f"{name}.ptlines.xml",
        name=name,
    )
    if (final / _MANIFEST).is_file():
        return result
    root.mkdir(parents=True, exist_ok=True)
    work = Path(tempfile.mkdtemp(prefix=f".{name}-", dir=root))
    try:
        log = _run_netconvert(inputs, typemaps, options, work, result)
        (work / "netconvert.log").write_text(log)
        (work / _MANIFEST).write_text(json.dumps(
            {"inputs": [str(p) for p in inputs], "typemaps": [str(t) for t in typemaps],
             "options": list(options), "netconvert": _netconvert_version(), "key": key},
            indent=1))
        publish_entry(work, final, _MANIFEST)
    finally:
        if work.exists():
            shutil.rmtree(work, ignore_errors=True)
    return result


def _check_import_inputs(osm_file, typemap_files, name) -> tuple[list[Path], list[Path], str]:
    """(OSM inputs, type maps, file prefix), every file present and the name plain."""
    inputs = _as_paths(osm_file)
    if not inputs:
        raise InputError("import_osm: no OSM file given")
    typemaps = [Path(t) for t in (typemap_files or ())]
    for f in inputs + typemaps:
        if not f.is_file():
            raise InputError(f"{f}: file not found")
    if name is None:
        name = inputs[0].name.split(".")[0] or "net"
    if not re.fullmatch(r"[A-Za-z0-9_.-]+", name):
        raise InputError(f"import_osm: name {name!r} must be letters, digits, '_', '.', '-'")
    return inputs, typemaps, name


def _run_netconvert(inputs: list[Path], typemaps: list[Path], options: tuple, work: Path,
                    result: ImportedNetwork) -> str:
    """netconvert in ``work`` (PBF converted to XML first); the outputs normalised in place.
    Returns netconvert's log (stderr)."""
    xml_inputs = []
    for i, f in enumerate(inputs):
        if f.name.endswith(".pbf"):
            xml = work / f"input{i}.osm"
            _pbf_to_osm(f, xml)
            xml_inputs.append(xml)
        else:
            xml_inputs.append(f.resolve())
    cmd = [
        str(netconvert_path()),
        "--osm-files", ",".join(str(p) for p in xml_inputs),
        "--output-file", result.net_file.name,
        "--ptstop-output", result.stops_file.name,
        "--ptline-output", result.lines_file.name,
        *options,
    ]
    if typemaps:
        cmd += ["--type-files", ",".join(str(t.resolve()) for t in typemaps)]
    proc = subprocess.run(cmd, cwd=work, capture_output=True, text=True, env=sumo_tool_env(), check=False)
    produced = [work / result.net_file.name, work / result.stops_file.name, work / result.lines_file.name]
    if proc.returncode != 0 or not all(p.is_file() for p in produced):
        err = _first_error(proc.stderr + "\n" + proc.stdout)
        raise InputError(f"{inputs[0]}: netconvert failed: {err}")
    _normalise(produced[0])
    _normalise(produced[1], drop_empty_lines=True)
    _normalise(produced[2])
    for p in work.glob("input*.osm"):
        p.unlink()
    return proc.stderr
