%YAML:1.0
---
image_width: 1280
image_height: 960
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: f
   data: [ 1600., 0., 640., 0., 1601., 480., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 8
   cols: 1
   dt: d
   data: [ 0.1, -0.2, 0., 0., 0.05, 0., 0., 0. ]
