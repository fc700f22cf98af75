"""Every field file the planner reads: GeoJSON and metric YAML (:mod:`.field_file`), and farm
files -- ISOXML task data (:mod:`.isoxml_file`), shapefiles, KML/KMZ and GeoPackages
(:mod:`.gis_file`) -- read into lon/lat shapes and made a field (:mod:`.farm_shapes`)."""

from __future__ import annotations

from pathlib import Path

from tractor_path_planner.farm_shapes import farm_kind, field_from_shapes
from tractor_path_planner.field_file import Field, FieldError, load_field


def read_field(path: Path | str, partfield: str | None = None) -> Field:
    """The field of ``path``, whatever its format (by its suffix, a folder, or a zip's content);
    ``partfield`` (an ISOXML partfield's designator or ID, a GIS polygon's name) picks one of a
    farm file holding several. Every problem is one line naming the file."""
    path = Path(path)
    kind = farm_kind(path)
    if kind == "isoxml":
        from tractor_path_planner.isoxml_file import read_isoxml

        return field_from_shapes(read_isoxml(path, partfield), str(path))
    if kind == "gis":
        from tractor_path_planner.gis_file import read_gis

        return field_from_shapes(read_gis(path, partfield), str(path))
    if partfield is not None:
        raise FieldError(f"{path}: --partfield picks a field of a farm file (ISOXML, shapefile, KML, GeoPackage); "
                         "this file holds one field")
    return load_field(path)
