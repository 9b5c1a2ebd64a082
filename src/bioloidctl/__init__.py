"""bioloidctl: models, kinematics, scenes, motions, servos, the CM-510 controller, walking and
simulation of the ROBOTIS Bioloid Premium humanoid (type A). The layers, bottom up: ``errors``,
``ax12``, ``fileio``, ``ranges``, ``optional``; ``model``; ``kinematics``; ``records``,
``scene``, ``motion``, ``servo``, ``engines``; ``gait``, ``controller``, ``sim``, ``view``;
``cli`` (docs/architecture.md)."""

__version__ = "0.1.0"
