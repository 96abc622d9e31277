"""The paper's perception, ROS-free: from an eye image to table-plane detections.

Modules (numpy and OpenCV only; the node, ``perception_node``, is the wiring):

- ``lens``: the pinhole camera, its radial distortion and the ray cast onto a plane;
- ``shapes``: each kind's known outline and mid-height, from the world's geometry;
- ``silhouette``: the completion of partial views (fit of the known outline);
- ``noise``: the extra noise of a noise factor k > 1;
- ``estimate``: regions of one frame -> detections (centroid, flags, completion, cast);
- ``labels``: the segmenter on a simulator's label image (entity ids per pixel);
- ``colour``: the segmenter on the RGB image alone, with ``association``.
"""
