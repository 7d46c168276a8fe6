"""Surfaces seen by the eye: the Surface pytree, the retinal field (two routes), the line-defect filter."""
