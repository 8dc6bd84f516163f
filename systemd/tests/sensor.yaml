%YAML:1.0
---
# A valid sensor model for the configuration tests (config.sh, deb.sh): what an integrator puts beside
# handeyed.toml on a real cell.
image_width: 1280
image_height: 1024
camera_matrix: !!opencv-matrix
   rows: 3
   cols: 3
   dt: d
   data: [ 2400., 0., 640., 0., 2400., 512., 0., 0., 1. ]
distortion_coefficients: !!opencv-matrix
   rows: 1
   cols: 5
   dt: d
   data: [ -0.05, 0.02, 0., 0., 0. ]
T_camera_laser: !!opencv-matrix
   rows: 4
   cols: 4
   dt: d
   data: [ 1., 0., 0., 0., 0., 0.8660254037844387, -0.5, 0., 0., 0.5, 0.8660254037844387, 0., 0., 0., 0., 1. ]
