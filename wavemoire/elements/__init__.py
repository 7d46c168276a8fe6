"""Thin optical elements on sample grids: lenses and apertures."""
