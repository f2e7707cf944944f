"""Engine adapters: the only code that imports a physics engine (one module per engine)."""
