"""The MuJoCo adapter: the scene as an MjSpec, the serial and lockstep adapters over one compiled
snapshot, and the engine's step as a compiled kernel for the fused loop."""
