"""Free-space propagation kernels (pure, jittable; public names are re-exported by :mod:`wavemoire`)."""
