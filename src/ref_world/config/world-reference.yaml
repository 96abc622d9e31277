# gaze_sim's node on the reference world (ref_world: no pybullet), for tools/trial and the
# sweeps' --params-file: tools/trial --params-file src/ref_world/config/world-reference.yaml
/gaze_sim:
  ros__parameters:
    world: reference
