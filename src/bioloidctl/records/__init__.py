"""The batch engine: records in and out, at library speed. JSON Lines and CSV read in blocks
(read-only maps of files, ``pread``, pipes and stdin: :mod:`.stream`), typed decoding of poses and
targets, error records and ``--keep-going``, an ordered pool of forked workers, template encoders
(:mod:`.stream`, :mod:`.encode`), and the fk/ik/com batches built on them (:mod:`.batch`).
Plain-text values as users type them live in :mod:`.plain`. Above ``kinematics``; below ``cli``,
which only parses options and calls these."""
