"""Engine adapters: the only code that imports a physics engine. One folder per engine
(``mujoco/``, ``pybullet/``, ``drake/``); beside them what they share — the robot description
loader and Pinocchio's model of it — and the cross-engine commands that compare them
(``equivalence``, ``contact-fit``, the surface equivalence)."""
