"""bioloidctl: kinematics, models, scenes, motions and servos of the Bioloid Premium humanoid."""

__version__ = "0.1.0"
