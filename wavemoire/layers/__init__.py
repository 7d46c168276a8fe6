"""Layered semi-transparent display stacks: patterns, materials, layers, scenes and the retinal render."""
