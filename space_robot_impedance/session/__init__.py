"""Each node's per-period rules as plain classes, without ROS: the controller's
(:class:`~.controller.ControllerSession`) and the simulator's
(:class:`~.simulator.SimulatorSession`). The nodes and the in-process loop call the same
ones, so a rule has one copy and is tested in milliseconds."""
