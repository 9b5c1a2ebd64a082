"""Scenes and files written for people and other tools: the posed robot composed from part
meshes (:mod:`.compose`, :mod:`.parts`: IGES/STEP through cascadio), written as glTF/GLB
(:mod:`.gltf`, animations :mod:`.animate`), VRML97 (:mod:`.vrml`), URDF (:mod:`.urdf`) and MJCF
(:mod:`.mjcf`), previews and workspace reports. Above ``kinematics``; below ``gait``, ``sim``,
``view`` and ``cli``."""
