"""Perception (thesis 2.2.1): point-cloud IO, table removal, normals and the surface lookup.

Flow: a scan (:func:`read_cloud`) -> drop the table plane (:func:`fit_table_plane`,
RANSAC + least squares) -> normals (:func:`normals_organized` on the line/beam grid,
:func:`normals_knn` otherwise) -> :class:`SurfaceMap` for the operator loop.
"""

from .io import Cloud, read_cloud, write_cloud
from .normals import normals_knn, normals_organized
from .pipeline import ProcessParams, ProcessResult, process_cloud, process_file
from .surface import SurfaceMap
from .table import TablePlane, fit_table_plane, remove_table

__all__ = ["Cloud", "read_cloud", "write_cloud", "normals_knn", "normals_organized", "ProcessParams",
           "ProcessResult", "process_cloud", "process_file", "SurfaceMap", "TablePlane", "fit_table_plane",
           "remove_table"]
