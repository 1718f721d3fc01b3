"""Plant and controller together, without ROS, one theme a folder: the in-process loop
and its verdict (:mod:`.loop`), recorded runs (:mod:`.runs`), pictures
(:mod:`.pictures`) and sweeps (:mod:`.sweep`)."""
