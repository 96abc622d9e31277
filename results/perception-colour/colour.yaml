# The colour segmenter's graph (sweep --perception-node --params-file): the perception node
# detects on the RGB image alone with its own data association, and the simulator takes the
# requests' entity ids as the perception's (it cannot know them): options find their entity
# by the target point, outcomes name the entity the request named.
/perception:
  ros__parameters:
    segmenter: colour
/gaze_sim:
  ros__parameters:
    request_ids: true
