%YAML:1.0
---
# ViSP-images/mbt/cube.xml <camera>: px, py, u0, v0 (no distortion model given).
image_width: 640
image_height: 480
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 547.7367575, 0., 338.7036994, 0., 542.0744058, 234.5083345, 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ 0., 0., 0., 0., 0. ]
