"""The Drake adapter: the scene in a MultibodyPlant (point or hydroelastic contact) and its
stepping, snapshot and contact record."""
