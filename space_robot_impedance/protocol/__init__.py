"""What the nodes agree on besides message types, ROS-free.

* :mod:`.stamps`: stamps as integer nanoseconds, and the command's tag (the state it
  answers).
* :mod:`.sync`: the controller's input synchronizers.
* :mod:`.templates`: the per-step messages' serialized layouts.
* :mod:`.bags`: what the package's bags say of themselves.
"""
