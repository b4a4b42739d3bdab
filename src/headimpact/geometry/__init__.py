"""Segmentation in -> labelled voxel head -> hexahedral mesh."""

from headimpact.geometry._build import MAX_RESOLUTION_MM, HeadModel, build_head, region_table
from headimpact.geometry._frame import RAS_TO_HEAD, ras_to_head_affine
from headimpact.geometry._gyral import (
    GyralSulcalPairs,
    classify_by_depth,
    sample_gyral_sulcal_pairs,
)
from headimpact.geometry._hexmesh import HexMesh
from headimpact.geometry._labels import (
    BUILTIN_HEAD,
    LabelMapping,
    Segmentation,
    load_mapping,
    load_segmentation,
)
from headimpact.geometry._layer import LayerReport, resolve_layer, shell_within
from headimpact.geometry._phantom import sphere_phantom
from headimpact.geometry._sheet import paper_membrane_thickness, sheet_thickness
from headimpact.geometry._smooth import (
    corner_quality,
    hex_volumes,
    interface_faces,
    smooth_interfaces,
    snap_to_ellipsoids,
)
from headimpact.geometry._voxelmesh import voxels_to_mesh
from headimpact.geometry._writers import (
    region_volume,
    write_mesh_inp,
    write_mesh_vtu,
    write_pairs_csv,
    write_regions_csv,
    write_slices_png,
)
from headimpact.regions import (
    BRAIN_BULK,
    REGION_ID,
    REGION_NAME,
    REGIONS,
    Region,
    region_id,
)

__all__ = [
    "sheet_thickness",
    "paper_membrane_thickness",
    "HexMesh",
    "Region",
    "REGIONS",
    "REGION_ID",
    "REGION_NAME",
    "BRAIN_BULK",
    "region_id",
    "voxels_to_mesh",
    "sphere_phantom",
    "resolve_layer",
    "shell_within",
    "smooth_interfaces",
    "snap_to_ellipsoids",
    "interface_faces",
    "hex_volumes",
    "corner_quality",
    "LayerReport",
    "build_head",
    "HeadModel",
    "region_table",
    "MAX_RESOLUTION_MM",
    "RAS_TO_HEAD",
    "ras_to_head_affine",
    "GyralSulcalPairs",
    "sample_gyral_sulcal_pairs",
    "classify_by_depth",
    "BUILTIN_HEAD",
    "LabelMapping",
    "Segmentation",
    "load_mapping",
    "load_segmentation",
    "region_volume",
    "write_mesh_vtu",
    "write_mesh_inp",
    "write_regions_csv",
    "write_pairs_csv",
    "write_slices_png",
]
