"""AX-12 servos over Dynamixel Protocol 1.0: the packets (:mod:`.protocol`), the control table as
data (:mod:`.control_table`), the bus with its retries and statistics (:mod:`.bus`), the ports
(:mod:`.transport`: serial, ``sim://``, ``cm510:`` toss mode; the only module that imports
pyserial), a simulated bus and its pty emulator (:mod:`.simulator`), safe poses and moves
(:mod:`.pose`) and the doctor (:mod:`.doctor`). Above ``model``; below ``controller``, ``view``
and ``cli``."""
