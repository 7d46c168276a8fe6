"""Meshes: triangulated surfaces with UVs (trimesh), and per-face arrays for the facet kernels."""
