"""ref_world: the reference world without pybullet (ref_world.world.ReferenceWorld), run
behind gaze_sim's node with ``world:=reference``."""
