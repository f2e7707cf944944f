"""The PyBullet adapter: the Bullet multibody built from Pinocchio's model of the URDF, its
contact models and surface bodies, and how well it reproduces the rotor armature."""
