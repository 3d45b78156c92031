"""Human demonstrations: RGB-D frames → hand keypoints → hand-model fit → ARCTIC sequences → smoothing.

Modules (each importable alone; heavy optional dependencies are imported lazily):
``frames`` (RealSense, .bag/.db3, PNG folders), ``detect`` (MediaPipe Hand Landmarker),
``lift`` (2D → 3D keypoints), ``skeleton`` (licence-free MANO-tree hand), ``mano`` (official MANO
without chumpy), ``fit`` (paper eq. 2, LM), ``arctic`` (raw / processed layouts), ``smooth``
(paper eq. 3), ``session`` (trajectory-guided capture), ``constants`` (keypoint orders).
"""
