"""The seam between the engine-free core and an engine: the ``Backend`` protocol and its
registry, the ``RobotState`` snapshot (and its batched form), the engine-neutral contact record
of a step, the per-step log a run hands to metrics, and the torque check made before every
engine step. An adapter implements this; nothing here imports an engine."""
