"""Motion pages: the page data (:mod:`.pages`), RoboPlus ``.mtn`` text (:mod:`.mtn`) and CM-510 /
CM-5 images (:mod:`.image`) read and written, ROBOTIS' player's timing (:mod:`.timing`), the
schedule every player shares (:mod:`.playback`), checks (:mod:`.check`), edits (:mod:`.edit`),
key frames from trajectories (:mod:`.keyframes`) and playing on servos (:mod:`.play`). Above
``kinematics``; below ``gait``, ``controller``, ``sim``, ``view`` and ``cli``."""
