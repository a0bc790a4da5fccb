"""What a user runs: the ``biped`` command line (:mod:`.cli`), the one-process demo
(:mod:`.demo`), the closed loop without ROS (:mod:`.closed_loop`), the recorder child process
(:mod:`.recorder_process`), bag replay (:mod:`.replay`) and the benchmarks (:mod:`.bench`)."""
