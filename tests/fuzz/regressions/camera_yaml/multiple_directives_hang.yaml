%YAML:1.%YAML:1.0
----i%YAML:1.0
----magimage%YAML:1.0
---
image_width: 1280
image_heig_ht: 960
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: f
   data: [ 1600., 0., 640., 0., 1601., 480., 0., 0., 1. ]
distoncv-m