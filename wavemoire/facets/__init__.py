"""Polygon facets: analytic triangle spectra (and, with their issue, 3D facets, textures and meshes)."""
