"""Geo-referencing and writers of flight plans and maps (pyproj, simplekml, geojson)."""
