"""Design by gradient descent and batch evaluation: parameters named by dotted paths into a scene, sweeps over them
(vmapped, sharded over devices and hosts) and bounded multi-start optimisation with optimistix."""
