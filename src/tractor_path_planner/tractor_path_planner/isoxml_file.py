"""ISOXML task data (ISO 11783-10, versions 3 and 4): a partfield in, a plan's partfield out.

Read with the ``isoxml`` library (its xsdata models of both versions' schemas and its
``isoxml_from_path``, which merges the external files ``XFR`` of version 4), after every XML
file was parsed once by ``defusedxml`` with document type declarations forbidden: the library
parses with the standard library's expat without limits of its own, and a task file has no use
for a DTD, so an entity-expansion bomb (or an external entity) is refused before anything
expands it. What is taken from a partfield (``PFD``):

* the **boundary**: its polygon of type 1 (partfield boundary; type 9, main field, where there
  is none), exterior ring ``LSG`` type 1, interior rings type 2 as obstacles. Version 3 rings
  are closed implicitly (the last point is not repeated); a ring is closed where it is open;
* **obstacles**: polygons of type 3 (water surface), 4 (building), 6 (obstacle), 12 (windbreak);
  line strings of type 7 (fence) and 9 (obstacle), buffered by half their width ``C`` [mm];
  points of type 5 (obstacle), buffered (:mod:`.farm_shapes`);
* the **headland**: a polygon of type 10;
* the **guidance**: version 4's guidance patterns ``GGP/GPN`` of type 1 (AB: the reference
  points A and B of its ``LSG`` type 5) and 2 (A+: point A and the heading ``G``, degrees
  clockwise from north), the line string's width ``C`` [mm] as the spacing. Curves, pivots and
  spirals are left out with a warning.

Unknown elements and attributes are skipped (the library's parser is set up so). The library
sniffs the version from the text ``VersionMajor="N"`` in the first kilobyte; the version is
taken here from the parsed root element instead, and a file that writes the attribute another
way (single quotes, a long root tag) is told it explicitly.
"""

from __future__ import annotations

import math
import re
import tempfile
import warnings
import zipfile
from dataclasses import replace
from decimal import Decimal
from pathlib import Path
from typing import Any

from shapely.geometry import LineString, Point, Polygon

from tractor_path_planner.farm_shapes import (
    LINE_OBSTACLE_HALF_WIDTH,
    ZIP_MEMBER_LIMIT,
    FarmShapes,
    Obstacle,
    RawGuidance,
    need_module,
)
from tractor_path_planner.field_file import Field, FieldError, GuidanceLine

TASKDATA = "TASKDATA.XML"
EXTERNAL_FILE = re.compile(r"[A-Z]{3}\d{5}\.XML", re.IGNORECASE)  # XFR files: PFD00001.XML
BOUNDARY_TYPES = ("1", "9")  # partfield boundary, else main field
OBSTACLE_POLYGON_TYPES = {"3": "water surface", "4": "building", "6": "obstacle", "12": "windbreak"}
OBSTACLE_LINE_TYPES = {"7": "fence", "9": "obstacle"}
HEADLAND_TYPE = "10"


def _code(value: Any) -> str | None:
    """An enumeration's code as in the file ("1"), whichever version's enum holds it."""
    return None if value is None else str(getattr(value, "value", value))


def read_isoxml(path: Path, partfield: str | None = None) -> FarmShapes:
    """The partfield of ISOXML task data at ``path`` (TASKDATA.XML, its folder, or a zip) named
    or numbered ``partfield`` (its designator or ID; needed where the file has several)."""
    where = str(path)
    need_module("defusedxml", where, "ISOXML task data")
    isoxml_io = need_module("isoxml.util.isoxml_io", where, "ISOXML task data")
    files = _xml_files(path, where)
    version = None
    for name, data in files.items():
        root = _vetted_root(data, f"{where}: {name}" if name != TASKDATA or path.is_dir() or path.suffix.lower() == ".zip"
                            else where)
        if name == TASKDATA:
            version = _version(root, where)
            for xfr in root.iter("XFR"):  # version 4's external files, named by their A attribute
                wanted = f"{xfr.get('A', '')}.XML".upper()
                if wanted not in files:
                    raise FieldError(f"{where}: TASKDATA.XML refers to the external file {wanted} (XFR), which is "
                                     "missing beside it")
    files = {name: _utf8(data, f"{where}: {name}") for name, data in files.items()}
    text = files[TASKDATA].decode("utf-8")
    if f'VersionMajor="{version}"' not in text[:1024]:  # the library sniffs this text (module docstring)
        text = re.sub(r"^(\s*<\?xml[^>]*\?>)?", lambda m: (m.group(0) or "") + f'<!-- VersionMajor="{version}" -->',
                      text, count=1)
        files[TASKDATA] = text.encode("utf-8")
    with tempfile.TemporaryDirectory() as folder:
        for name, data in files.items():
            (Path(folder) / name).write_bytes(data)
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                task_data, _ = isoxml_io.isoxml_from_path(Path(folder), external_files="merge", read_bin_files=False)
        except AssertionError:
            raise FieldError(f"{where}: an external file (XFR) that TASKDATA.XML refers to is missing") from None
        except (ValueError, TypeError, KeyError, AttributeError) as exc:
            raise FieldError(f"{where}: not valid ISOXML task data (version {version}): "
                             f"{' '.join(str(exc).split())}") from None
    pfd = _choose(task_data.partfields, partfield, where)
    shapes = _partfield_shapes(pfd, where)
    return replace(shapes, warnings=shapes.warnings + _converter_warnings(caught, version, where),
                   farm_links=_farm_links(task_data, pfd))


def _farm_links(task_data: Any, pfd: Any) -> tuple[tuple[str, tuple[tuple[str, Any], ...]], ...]:
    """The partfield's customer (CTR, its E) and farm (FRM, its F) as plain attributes, so an
    export keeps the links an FMIS files the field under (module docstring)."""
    import dataclasses
    import enum

    def plain(record: Any) -> tuple[tuple[str, Any], ...]:  # by XML attribute (v3 and v4 name CTR B apart)
        return tuple((f.metadata.get("name", f.name), getattr(record, f.name)) for f in dataclasses.fields(record)
                     if isinstance(getattr(record, f.name), (str, int, Decimal))
                     and not isinstance(getattr(record, f.name), enum.Enum))

    links = []
    for tag, ref, records in (("CTR", pfd.customer_id_ref, task_data.customers), ("FRM", pfd.farm_id_ref, task_data.farms)):
        record = next((r for r in records if ref is not None and r.id == ref), None)
        if record is not None:
            links.append((tag, plain(record)))
    return tuple(links)


def _converter_warnings(caught: list[warnings.WarningMessage], version: str | None, where: str) -> tuple[str, ...]:
    """The library's (xsdata's) warnings of values its version's schema does not list, one
    project line each kind: e.g. a version 3 file's point type 5 (an obstacle point, as version 4
    defines it), which the library keeps as written and :func:`_partfield_shapes` reads."""
    said: dict[str, str] = {}
    for caught_warning in caught:
        text = " ".join(str(caught_warning.message).split())
        found = re.match(r"Failed to convert value for `([\w.]+)` `([^`]*)` is not a valid `(\w+)`", text)
        if type(caught_warning.message).__name__ != "ConverterWarning" or not found:
            continue
        element, value, _ = found.groups()
        meaning = " (read as an obstacle point, as version 4 defines it)" if (element, value) == ("Point.type", "5") \
            else " (kept as written)"
        said.setdefault(f"{element} {value}", f"{where}: {element} = {value} is not a value of ISOXML version "
                                              f"{version}'s schema{meaning}")
    return tuple(said.values())


def _utf8(data: bytes, where: str) -> bytes:
    """The XML in UTF-8, its declaration saying so: the library reads every file as UTF-8 text
    (a terminal's ISO-8859-1 export with an umlaut in a designator would not read)."""
    declared = re.match(rb"^(?:\xef\xbb\xbf)?\s*<\?xml[^>]*encoding=[\"']([A-Za-z0-9._-]+)[\"']", data)
    encoding = declared.group(1).decode("ascii") if declared else "utf-8"
    try:
        text = data.decode("utf-8-sig" if encoding.lower().replace("_", "-") in ("utf-8", "utf8") else encoding)
    except (LookupError, UnicodeDecodeError) as exc:
        raise FieldError(f"{where}: cannot decode it as its declared encoding {encoding}: {exc}") from None
    if declared:
        text = re.sub(r"encoding=[\"'][A-Za-z0-9._-]+[\"']", 'encoding="UTF-8"', text, count=1)
    return text.encode("utf-8")


def _xml_files(path: Path, where: str) -> dict[str, bytes]:
    """TASKDATA.XML (under that name) and the external files beside it, from a file, a folder
    (or its TASKDATA/ folder) or a zip (anywhere in it; the shallowest)."""
    if path.suffix.lower() == ".zip" and path.is_file():
        with zipfile.ZipFile(path) as archive:
            members = [m for m in archive.infolist() if not m.is_dir()]
            tasks = sorted((m for m in members if m.filename.rsplit("/", 1)[-1].upper() == TASKDATA),
                           key=lambda m: m.filename.count("/"))
            if not tasks:
                raise FieldError(f"{where}: the zip holds no TASKDATA.XML")
            folder = tasks[0].filename.rpartition("/")[0]
            files = {}
            for member in members:
                parent, _, name = member.filename.rpartition("/")
                if parent != folder or not (name.upper() == TASKDATA or EXTERNAL_FILE.fullmatch(name)):
                    continue
                if member.file_size > ZIP_MEMBER_LIMIT:
                    raise FieldError(f"{where}: {member.filename} unpacks to {member.file_size} bytes, more than "
                                     f"{ZIP_MEMBER_LIMIT} (refused)")
                files[TASKDATA if name.upper() == TASKDATA else name.upper()] = archive.read(member)
            return files
    if path.is_dir():
        found = [p for d in (path, path / "TASKDATA") if d.is_dir() for p in d.iterdir() if p.name.upper() == TASKDATA]
        if not found:
            raise FieldError(f"{where}: the folder holds no TASKDATA.XML (ISOXML task data)")
        path = found[0]
    if not path.is_file():
        raise FieldError(f"{where}: no such ISOXML file (expected TASKDATA.XML, its folder or a zip)")
    files = {TASKDATA: path.read_bytes()}
    for sibling in path.parent.iterdir():
        if sibling != path and EXTERNAL_FILE.fullmatch(sibling.name) and sibling.is_file():
            files[sibling.name.upper()] = sibling.read_bytes()
    return files


def _vetted_root(data: bytes, where: str) -> Any:
    """The root element, parsed by defusedxml with DTDs forbidden (module docstring)."""
    import defusedxml
    import defusedxml.ElementTree as safe

    try:
        return safe.fromstring(data, forbid_dtd=True)
    except defusedxml.DTDForbidden:
        raise FieldError(f"{where}: the XML has a document type declaration (DTD), which ISOXML task data does not "
                         "use; refused (entity expansion)") from None
    except defusedxml.DefusedXmlException as exc:
        raise FieldError(f"{where}: refused unsafe XML ({type(exc).__name__}: entities)") from None
    except safe.ParseError as exc:
        raise FieldError(f"{where}: not well-formed XML: {exc}") from None


def _version(root: Any, where: str) -> str:
    if root.tag != "ISO11783_TaskData":
        raise FieldError(f"{where}: the root element is <{root.tag}>, expected <ISO11783_TaskData> (ISOXML task data)")
    version = str(root.attrib.get("VersionMajor", "")).strip()
    if version not in ("3", "4"):
        raise FieldError(f"{where}: ISO11783_TaskData VersionMajor {version or '(missing)'!r}: versions 3 and 4 are read")
    return version


def _label(pfd: Any) -> str:
    return f"partfield {pfd.id} {pfd.designator!r}" if pfd.designator else f"partfield {pfd.id}"


def _choose(partfields: list[Any], wanted: str | None, where: str) -> Any:
    if not partfields:
        raise FieldError(f"{where}: the task data holds no partfield (PFD)")
    listing = ", ".join(_label(p) for p in partfields)
    if wanted is None:
        if len(partfields) > 1:
            raise FieldError(f"{where}: {len(partfields)} partfields ({listing}): choose one with --partfield NAME|ID")
        return partfields[0]
    key = wanted.strip().casefold()
    for pfd in partfields:
        if key in (str(pfd.id or "").casefold(), str(pfd.designator or "").strip().casefold()):
            return pfd
    raise FieldError(f"{where}: --partfield {wanted!r}: no such partfield (the file has {listing})")


def _points(line: Any) -> list[tuple[float, float]]:
    return [(float(p.east), float(p.north)) for p in line.points if p.east is not None and p.north is not None]


def _closed(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    return points + [points[0]] if points and points[0] != points[-1] else points


def _polygon(pln: Any, where: str, what: str) -> tuple[list[tuple[float, float]], list[list[tuple[float, float]]]]:
    """Exterior and interior rings [lon, lat] of a PLN, each closed."""
    exterior = [_closed(_points(ls)) for ls in pln.line_strings if _code(ls.type) != "2"]
    interior = [_closed(_points(ls)) for ls in pln.line_strings if _code(ls.type) == "2"]
    if len(exterior) != 1:
        raise FieldError(f"{where}: {what}: expected one exterior ring (LSG type 1), got {len(exterior)}")
    return exterior[0], interior


def _partfield_shapes(pfd: Any, where: str) -> FarmShapes:
    label = _label(pfd)
    polygons = list(pfd.polygons)
    boundaries = next(([p for p in polygons if _code(p.type) == t] for t in BOUNDARY_TYPES
                       if any(_code(p.type) == t for p in polygons)), [])
    if not boundaries:
        raise FieldError(f"{where}: {label} has no boundary polygon (PLN of type 1, partfield boundary)")
    warnings = []
    rings = [_polygon(p, where, f"{label}: boundary polygon {getattr(p, 'id', None) or k}")
             for k, p in enumerate(boundaries)]
    rings.sort(key=lambda r: -abs(Polygon(r[0]).area) if len(r[0]) >= 4 else 0.0)
    if len(rings) > 1:
        warnings.append(f"{where}: {label}: {len(rings)} boundary polygons; the largest is planned, the others left out")
    exterior, interior = rings[0]
    obstacles: list[Obstacle] = []
    headland = None
    for k, pln in enumerate(polygons):
        kind = _code(pln.type)
        what = f"{label}: polygon {getattr(pln, 'id', None) or pln.designator or k}"
        if kind in OBSTACLE_POLYGON_TYPES:
            outer, holes = _polygon(pln, where, what)
            obstacles.append(Obstacle(f"{what} ({OBSTACLE_POLYGON_TYPES[kind]})", Polygon(outer),
                                      name=str(pln.designator or "").strip()))
        elif kind == HEADLAND_TYPE:
            outer, holes = _polygon(pln, where, what)
            headland = Polygon(outer, holes)
    for k, lsg in enumerate(pfd.line_strings):
        if _code(lsg.type) in OBSTACLE_LINE_TYPES and len(_points(lsg)) >= 2:
            half = 0.5e-3 * lsg.width if lsg.width else LINE_OBSTACLE_HALF_WIDTH
            obstacles.append(Obstacle(f"{label}: line {getattr(lsg, 'id', None) or k}", LineString(_points(lsg)), half,
                                      str(getattr(lsg, "designator", None) or "").strip()))
    for k, pnt in enumerate(pfd.points):
        if _code(pnt.type) == "5" and pnt.east is not None and pnt.north is not None:
            obstacles.append(Obstacle(f"{label}: point {getattr(pnt, 'id', None) or k}",
                                      Point(float(pnt.east), float(pnt.north)),
                                      name=str(getattr(pnt, "designator", None) or "").strip()))
    guidance, skipped = _guidance(pfd)
    warnings += [f"{where}: {label}: guidance pattern {g} is not a straight line (AB or A+): left out" for g in skipped]
    name = str(pfd.designator or pfd.id or "partfield").strip()
    return FarmShapes(name, label, (tuple(exterior), *(tuple(r) for r in interior)), tuple(obstacles), headland,
                      tuple(guidance), tuple(warnings), order="isoxml")


def _guidance(pfd: Any) -> tuple[list[RawGuidance], list[str]]:
    lines, skipped = [], []
    for group in getattr(pfd, "guidance_groups", None) or []:
        for gpn in group.guidance_patterns:
            kind = _code(gpn.type)
            name = str(gpn.designator or group.designator or gpn.id)
            track = next((ls for ls in gpn.line_strings if _code(ls.type) == "5"), None)
            points = list(track.points) if track is not None else []
            spacing = 1e-3 * track.width if track is not None and track.width else None
            a = next((p for p in points if _code(p.type) == "6"), points[0] if points else None)
            b = next((p for p in points if _code(p.type) == "7"), points[-1] if len(points) > 1 else None)
            if kind == "1" and a is not None and b is not None:
                lines.append(RawGuidance(name, str(gpn.id), "AB", (float(a.east), float(a.north)),
                                         (float(b.east), float(b.north)), None, spacing))
            elif kind == "2" and a is not None and gpn.heading is not None:
                lines.append(RawGuidance(name, str(gpn.id), "A+", (float(a.east), float(a.north)), None,
                                         float(gpn.heading), spacing))
            else:
                skipped.append(f"{gpn.id} {name!r}")
    return lines, skipped


def write_isoxml(out_dir: Path, field_: Field, guidance: GuidanceLine, headland: Polygon | None = None) -> Path:
    """A TASKDATA folder in ``out_dir`` (version 4.3, written with the ``isoxml`` library) with
    one partfield (with the source's customer and farm, ``field_.farm_links``): the boundary with
    the obstacles as interior rings, ``headland`` (the ring
    inside the boundary) as a polygon of type 10, and ``guidance`` as an AB guidance pattern
    whose line string's width is its spacing [mm]. Returns the folder."""
    where = str(out_dir)
    need_module("isoxml", where, "ISOXML task data")
    import isoxml.models.base.v4 as iso
    from isoxml.util.isoxml_io import isoxml_to_dir

    if field_.origin is None:
        raise FieldError(f"{field_.source}: an ISOXML export needs a field placed on the Earth (GeoJSON, a farm file, "
                         "or a metric YAML with 'origin')")
    to_lonlat = field_.origin.to_lonlat

    def point(lonlat: list[float], kind: Any) -> Any:
        return iso.Point(type=kind, east=round(Decimal(lonlat[0]), 9), north=round(Decimal(lonlat[1]), 9))

    def ring(coords: Any, kind: Any) -> Any:
        return iso.LineString(type=kind, points=[point(p, iso.PointType.Other) for p in to_lonlat(list(coords))])

    def polygon(shape: Polygon, kind: Any, ident: str, holes: Any = ()) -> Any:
        lines = [ring(shape.exterior.coords, iso.LineStringType.PolygonExterior)]
        lines += [ring(h, iso.LineStringType.PolygonInterior) for h in holes]
        return iso.Polygon(type=kind, id=ident, area=int(round(shape.area)), line_strings=lines)

    polygons = [polygon(field_.boundary, iso.PolygonType.PartfieldBoundary, "PLN1",
                        [o.exterior.coords for o in field_.obstacles])]
    if headland is not None and isinstance(headland, Polygon) and not headland.is_empty:
        polygons.append(polygon(headland, iso.PolygonType.Headland, "PLN2", [r.coords for r in headland.interiors]))
    a, b = to_lonlat([guidance.a, guidance.b])
    track = iso.LineString(type=iso.LineStringType.GuidancePattern, id="LSG1",
                           width=None if guidance.spacing is None else int(round(1e3 * guidance.spacing)),
                           points=[point(a, iso.PointType.GuidanceReferenceA), point(b, iso.PointType.GuidanceReferenceB)])
    pattern = iso.GuidancePattern(id="GPN1", designator=guidance.name, type=iso.GuidancePatternType.AB,
                                  propagation_direction=iso.GuidancePatternPropagationDirection.BothDirections,
                                  extension=iso.GuidancePatternExtension.FromBothFirstAndLastPoint,
                                  heading=round(Decimal((90.0 - math.degrees(guidance.angle)) % 360.0), 6),
                                  line_strings=[track])
    links = {tag: dict(values) for tag, values in field_.farm_links}  # the source's customer and farm

    def record(kind: Any, attributes: dict[str, Any]) -> Any:  # from its XML attributes
        import dataclasses

        return kind(**{f.name: attributes[f.metadata["name"]] for f in dataclasses.fields(kind)
                       if f.metadata.get("name") in attributes})

    customers = [record(iso.Customer, links["CTR"])] if "CTR" in links else []
    farms = [record(iso.Farm, links["FRM"])] if "FRM" in links else []
    if farms and farms[0].customer_id_ref not in [c.id for c in customers]:
        farms[0].customer_id_ref = None  # a farm's own customer link only where that customer is written
    partfield = iso.Partfield(id="PFD1", designator=field_.name, area=int(round(field_.area.area)), polygons=polygons,
                              customer_id_ref=customers[0].id if customers else None,
                              farm_id_ref=farms[0].id if farms else None,
                              guidance_groups=[iso.GuidanceGroup(id="GGP1", designator=guidance.name,
                                                                 guidance_patterns=[pattern])])
    task_data = iso.Iso11783TaskData(version_minor=iso.Iso11783TaskDataVersionMinor.VALUE_3,
                                     management_software_manufacturer="tractor-sil",
                                     management_software_version="0.1.0",
                                     data_transfer_origin=iso.Iso11783TaskDataDataTransferOrigin.FMIS,
                                     customers=customers, farms=farms, partfields=[partfield])
    folder = out_dir / "TASKDATA"
    folder.mkdir(parents=True, exist_ok=True)
    isoxml_to_dir(folder, task_data)
    return folder
