"""stereotrack's georeferencing package: CRSs (pyproj), the local ENU frame, control points and their sanity
checks, similarity alignment, exports (CSV/GeoJSON/KML/GPX + metadata), accuracy reports and figures, GNSS
log readers and the RTK comparison. Imports pyproj and photogrammetry's shared types, never ``tracking``."""
